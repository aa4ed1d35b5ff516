"""Delay relay: emulates the radio link that carries vehicle k-1's control to vehicle k (Section V).

Subscribes to ``input`` (the launcher remaps it to ``/vehicle_<k-1>/control``) and publishes
every message it does not lose on ``output`` (remapped to ``/vehicle_<k>/predecessor_control``),
both of ``message_type`` (geometry_msgs/msg/AccelStamped by default; TwistStamped for a PATH
follower's leader-speed link, ``/vehicle_0/speed`` to ``/vehicle_<k>/leader_speed``) with
PERIODIC_QOS. A message is published unchanged: its ``header.stamp``, the sender's sample time,
is kept.

For each message the link model (platoon_ros.core.delay, parameters ``delay_model``,
``delay_s``, ``jitter_s``, ``min_delay_s``, ``max_delay_s``, ``loss_probability``, ``seed``)
draws whether it is lost and its delay d, counted from the moment the radio takes the message
(its *origin*): the message is *due* at origin + d on the node's clock, and is delivered as
follows.

Link faults (core.delay's module docstring; all off by default): bursty Gilbert-Elliott loss
(``ge_p_good_to_bad``, ``ge_p_bad_to_good``, ``ge_loss_good``, ``ge_loss_bad``), delay spikes
(``spike_probability``, ``spike_delay_s``), reordering (``reorder_probability``,
``reorder_delay_s``: the message is simply due later than newer ones), duplicates
(``duplicate_probability``, ``duplicate_delay_s``: the copy is a second publication of the same
bytes, same stamp, due at origin + its own delay, delivered like any message) and outages
(``outages_s``, flattened windows [t1_0, t2_0, t1_1, t2_1, ...]: a message whose origin is in a
window is lost). Link time, for the outages, is the origin minus the origin of the first message
the relay received (s): the stamp of vehicle k-1's first control is the run's start.

``realtime`` (wall clock; use_sim_time must be false)
    The origin is the wall time at which the relay received the message: like a real radio the
    link adds d to whatever the sender's computation took. A dedicated thread publishes each
    held message at its due time, in due-time order (so jitter may reorder messages). Achieved
    delay = wall time of publication - origin. The follower still finds u_{k-1}(t - theta) by
    the stamp; a delay that, with the sender's latency, exceeds theta makes it wait or hold.

    Timing is at the mercy of the OS scheduler. Measured on the 2-core development machine at
    100 Hz while other processes kept its load average at 3-10, the scheduling error (achieved
    minus drawn delay) had a p50 of 0.15-0.5 ms in every configuration. Its p99 was 1-130 ms
    under normal scheduling, 0.5-2.6 ms with only the delivery thread under SCHED_FIFO, and
    0.4-2 ms (mostly under 0.9 ms) with the whole process under SCHED_FIFO. So where timing
    matters, start the relay under ``chrt -f 10`` (ROS launch: ``prefix='chrt -f 10'``; it
    needs CAP_SYS_NICE or RLIMIT_RTPRIO). A 1 ms polling timer did worse than the thread (p50
    0.5-0.8 ms, 16 % of a core against 8-10 %), and a one-shot timer per message did about as
    well as the thread.
``lockstep`` (sim time, taken from the /clock ticks themselves; no use_sim_time)
    The origin is the message's stamp: a control stamped t_n is sent while the sim clock stands
    at t_n. The relay subscribes to /clock itself. On each tick t it publishes, in stamp order,
    every held message due at or before t: due times round up to the next tick, and the release
    is tied to the tick message, not to the node's clock. A message that arrives after the tick it
    was due at is published at once; it is late if an earlier tick than the latest one was
    already at or past its due time. Achieved delay = release tick - stamp. Two runs with the
    same seed and the same ticks release the same messages at the same ticks.

    Watermarks. Once the relay has both the tick t and vehicle k-1's control stamped t (controls
    come in stamp order, so it has every control stamped up to t), everything due by t has been
    published. If the control the follower needs at t, stamped t - ``theta_s``, is not among
    them (lost, or due later), the relay then publishes a *watermark* stamped t on ``output``
    (``frame_id`` ``watermark``, value NaN; platoon_ros.nodes.interfaces); with ``theta_s`` < 0
    it does so at every tick. On the same topic, from the same writer, it arrives after those
    controls, so the follower learns deterministically that the control will not come in time
    (its degraded modes, platoon_ros.core.follower) instead of waiting for it forever; a link
    that delivers in time sends none.

In both modes a message whose delay is 0 is published on receipt (in lockstep without waiting
for a tick) and is never late.

The relay does not know theta. A message due later than theta after its stamp is delivered
like any other, at its due time; deciding what to do with a predecessor control that is missing
or arrives after the follower needed it is the follower's business.

Every ``stats_period_s`` (of wall time in realtime, of tick time in lockstep, and of wall time in
lockstep before the first tick) the relay publishes on /diagnostics a
DiagnosticArray with one status ``platoon/<link_name>``: counts (received, delivered, dropped,
late, held, and per fault: lost_random, lost_burst, lost_outage, spiked, reordered, duplicated,
out_of_order), achieved delay mean/p50/p99/max (s) and the configured model; level OK, WARN once
anything was dropped, late, spiked, held back or duplicated.

Invalid parameters end the node at start-up with exit status 2 and one line on stderr naming
the parameter and what was expected. docs/interfaces.md lists parameters, ranges and defaults.
"""
import heapq
import itertools
import math
import re
import sys
import threading
from typing import NamedTuple

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from platoon_ros.core.delay import DELAY_MODELS, LinkConfig, LinkModel, LinkStatistics
from platoon_ros.core.lane import next_in_lane, predecessor_at, schedule_from_flat
from platoon_ros.nodes import _cdr, interfaces
from platoon_ros.nodes.membership import RunMembership
from platoon_ros.nodes.parameters import ParameterError, declare
from platoon_ros.nodes.spin import parse_node_args, run_nodes

NODE_NAME = 'delay_relay'
#: Relative topic names; the launcher remaps them per link.
INPUT = 'input'
OUTPUT = 'output'

#: Upper end of every duration parameter's range (s).
MAX_DURATION_S = 60.0
_VEHICLE_NAMESPACE = re.compile(r'/vehicle_(\d+)')


class _Held(NamedTuple):
    """A message waiting for its due time; ordered (as a tuple, in the heap) by due time, then
    stamp, then arrival ``seq``, which is unique, so the later fields are never compared."""

    due_ns: int
    stamp_ns: int
    seq: int
    origin_ns: int
    delay_ns: int
    msg: bytes


class DelayRelay(Node):
    """The relay of the module docstring: one node per link.

    :attr:`stats` holds the link's :class:`~platoon_ros.core.delay.LinkStatistics`; read it
    through :meth:`diagnostic_status` (which takes the lock the delivery thread uses) while the
    node runs.

    :raises ParameterError: if a parameter is invalid.
    """

    def __init__(self, **node_options) -> None:
        """:param node_options: keyword arguments of ``rclpy.node.Node`` (``namespace``,
            ``cli_args``, ``parameter_overrides``...), as the composed runner passes them."""
        super().__init__(NODE_NAME, **node_options)
        self._read_parameters()
        self.membership = RunMembership(self)
        self.stats = LinkStatistics()
        self._link = LinkModel(self.link_config, self.seed)
        self._held: list[_Held] = []
        self._arrivals = itertools.count()
        self._first_origin_ns: int | None = None  # link time 0, for the outages
        # Guards _held, stats and the ticks; the realtime delivery thread waits on it.
        self._lock = threading.Condition()
        self._latest_tick_ns: int | None = None
        self._previous_tick_ns: int | None = None
        self._latest_input_ns: int | None = None  # lockstep: stamp of the newest control received
        self._watermark_ns: int | None = None     # lockstep: the newest tick decided for watermarks
        self._first_tick_ns: int | None = None
        self._published: set[int] = set()         # lockstep: stamps published that a tick still needs
        self._stopping = False

        message_type = interfaces.RELAY_MESSAGE_TYPES[self.message_type]
        self._output = self.create_publisher(message_type, OUTPUT, interfaces.PERIODIC_QOS)
        self._diagnostics = self.create_publisher(
            DiagnosticArray, interfaces.DIAGNOSTICS, interfaces.DIAGNOSTICS_QOS)
        # Controls and ticks are read raw and forwarded as the bytes received (nodes/_cdr.py).
        self._expected_period = None  # with input_schedule: the next period to take, in stamp order
        self._waiting: dict[int, bytes] = {}
        if not self.input_schedule:
            self._inputs = [self.create_subscription(
                message_type, INPUT, self._on_input, interfaces.PERIODIC_QOS, raw=True)]
        else:
            self._expected_period = next_in_lane(self.input_schedule, 0)
            self._inputs = [self.create_subscription(
                message_type, f'{interfaces.vehicle_namespace(source)}/{interfaces.CONTROL}',
                self._scheduled_input(source), interfaces.PERIODIC_QOS, raw=True)
                for source in sorted({source for _, source in self.input_schedule if source >= 0})]
        self._clock_input = None
        self._delivery_thread = None
        self._next_stats_tick_ns = 0
        if self.mode == 'lockstep':
            self._clock_input = self.create_subscription(
                Clock, interfaces.CLOCK, self._on_clock, interfaces.CLOCK_QOS, raw=True)
            # Until the first tick the status (is the link matched?) goes out on the wall clock.
            self.create_timer(self.stats_period_s, self._publish_diagnostics_before_ticks,
                              clock=rclpy.clock.Clock())
        else:
            self._delivery_thread = threading.Thread(
                target=self._deliver_on_time, name=f'{self.link_name}_delivery', daemon=True)
            self._delivery_thread.start()
            self.create_timer(self.stats_period_s, self._publish_diagnostics)
        self.get_logger().info(
            f'{self.link_name}: {self.mode}, {self.link_config}, seed {self.seed}')
        self.membership.announce_ready()

    # --- parameters -------------------------------------------------------------------------------

    def _read_parameters(self) -> None:
        """Declare, read and check every parameter; the one place where they are validated."""
        self.mode = declare(self, 'mode', 'realtime', 'lockstep: sim time, messages released by '
                            '/clock ticks; realtime: the wall clock', choices=interfaces.MODES)
        self.message_type = declare(self, 'message_type', 'geometry_msgs/msg/AccelStamped',
                                    'type of input and output (a header, then the value in linear.x)',
                                    choices=tuple(interfaces.RELAY_MESSAGE_TYPES))
        values = {
            'delay_model': declare(self, 'delay_model', 'constant', 'delay distribution of the link',
                                   choices=DELAY_MODELS),
            'delay_s': declare(self, 'delay_s', 0.0, 'constant: the delay; uniform: the largest '
                               'delay; normal: the mean delay (s)', 0.0, MAX_DURATION_S),
            'jitter_s': declare(self, 'jitter_s', 0.0, 'uniform: delays in [delay_s - jitter_s, '
                                'delay_s]; normal: standard deviation (s)', 0.0, MAX_DURATION_S),
            'min_delay_s': declare(self, 'min_delay_s', 0.0, 'normal: smallest delay after '
                                   'clipping (s)', 0.0, MAX_DURATION_S),
            'max_delay_s': declare(self, 'max_delay_s', 1.0, 'normal: largest delay after '
                                   'clipping (s)', 0.0, MAX_DURATION_S),
            'loss_probability': declare(self, 'loss_probability', 0.0, 'probability that a '
                                        'message is lost (i.i.d.)', 0.0, 1.0),
            'ge_p_good_to_bad': declare(self, 'ge_p_good_to_bad', 0.0, 'bursty loss: probability '
                                        'that the Gilbert-Elliott chain moves from good to bad at a '
                                        'message (0: no bursty loss)', 0.0, 1.0),
            'ge_p_bad_to_good': declare(self, 'ge_p_bad_to_good', 1.0, 'bursty loss: probability '
                                        'of moving from bad to good (1/mean stay in bad, messages)',
                                        0.0, 1.0),
            'ge_loss_good': declare(self, 'ge_loss_good', 0.0, 'bursty loss: loss probability in '
                                    'the good state', 0.0, 1.0),
            'ge_loss_bad': declare(self, 'ge_loss_bad', 1.0, 'bursty loss: loss probability in the '
                                   'bad state', 0.0, 1.0),
            'spike_probability': declare(self, 'spike_probability', 0.0, 'probability that a '
                                         'message\'s delay spikes', 0.0, 1.0),
            'spike_delay_s': declare(self, 'spike_delay_s', 0.0, 'what a spike adds to the delay '
                                     '(s)', 0.0, MAX_DURATION_S),
            'reorder_probability': declare(self, 'reorder_probability', 0.0, 'probability that a '
                                           'message is held back behind newer ones', 0.0, 1.0),
            'reorder_delay_s': declare(self, 'reorder_delay_s', 0.0, 'what holding back adds to '
                                       'the delay (s; > 0 if reorder_probability > 0)', 0.0,
                                       MAX_DURATION_S),
            'duplicate_probability': declare(self, 'duplicate_probability', 0.0, 'probability '
                                             'that a message is delivered twice', 0.0, 1.0),
            'duplicate_delay_s': declare(self, 'duplicate_delay_s', 0.0, 'what the copy\'s delay '
                                         'adds to its own draw from the delay model (s)', 0.0,
                                         MAX_DURATION_S),
        }
        # Declared by type: a [] default would be typed BYTE_ARRAY and refuse lists of doubles.
        outages = declare(self, 'outages_s', Parameter.Type.DOUBLE_ARRAY, 'outage windows of link '
                          'time [t1_0, t2_0, t1_1, t2_1, ...] (s): messages sent in [t1, t2) are '
                          'lost; link time 0 is the first message') or []
        if len(outages) % 2:
            raise ParameterError(self.get_name(), 'outages_s', 'expected pairs [t1_0, t2_0, t1_1, '
                                 f't2_1, ...] (s), got {len(outages)} values')
        values['outages_s'] = tuple(zip(outages[::2], outages[1::2]))
        self.seed = declare(self, 'seed', 0, 'seed of the link model generator', 0, 2**31 - 1)
        link_name = declare(self, 'link_name', '', 'status name platoon/<link_name> on '
                            '/diagnostics; empty: link_<k-1>_<k> from the namespace /vehicle_<k>')
        self.stats_period_s = declare(self, 'stats_period_s', 1.0, 'period of the /diagnostics '
                                      'status on the node clock (s)', 0.001, 3600.0)
        if self.mode == 'realtime' and self.get_parameter('use_sim_time').value:
            raise ParameterError(self.get_name(), 'use_sim_time', 'expected false in realtime mode '
                                 '(the relay runs on the wall clock), got true')
        try:
            self.link_config = LinkConfig(**values)
        except ValueError as error:
            # The core's messages start with the name of the argument, which is the parameter's.
            name, _, message = str(error).partition(': ')
            raise ParameterError(self.get_name(), name, message) from None
        self.link_name = link_name or self._default_link_name()
        flat = declare(self, 'input_schedule', Parameter.Type.INTEGER_ARRAY, 'lane events (lockstep): the '
                       'vehicles whose controls the link carries, [from_period, vehicle, ...]; vehicle -1: none; '
                       'unset: the input topic') or []
        self.period_ns = interfaces.seconds_to_ns(declare(
            self, 'control_period_s', 0.01, 'control period (s), to read periods from stamps with input_schedule',
            1e-6, 1.0))
        try:
            self.input_schedule = schedule_from_flat(flat)
        except ValueError as error:
            raise ParameterError(self.get_name(), 'input_schedule', str(error)) from None
        if flat and self.mode != 'lockstep':
            raise ParameterError(self.get_name(), 'input_schedule', 'expected lockstep mode (the schedule is in '
                                 f'periods of sim time), got mode {self.mode}')
        self.theta_ns = interfaces.seconds_to_ns(declare(
            self, 'theta_s', -1.0, 'lockstep: the delay the follower compensates (s); a watermark goes out at a '
            'tick only when the control stamped tick - theta_s has not been published by then; < 0: at every tick',
            -1.0, MAX_DURATION_S))

    def _default_link_name(self) -> str:
        """``link_<k-1>_<k>`` for the namespace ``/vehicle_<k>``, k >= 1."""
        match = _VEHICLE_NAMESPACE.fullmatch(self.get_namespace())
        if match is None or int(match.group(1)) < 1:
            raise ParameterError(self.get_name(), 'link_name', 'expected a name such as link_0_1 '
                                 f'(there is no default in namespace {self.get_namespace()!r}, '
                                 'only in /vehicle_<k>, k >= 1), got an empty string')
        k = int(match.group(1))
        return f'link_{k - 1}_{k}'

    def _stop_delivery_thread(self) -> None:
        """Stop the realtime delivery thread; messages still held are discarded."""
        with self._lock:
            self._stopping = True
            self._lock.notify()
        self._delivery_thread.join(timeout=1.0)

    # --- messages ---------------------------------------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_input(self, msg: bytes) -> None:
        """Draw the message's fate; drop it, or publish it (and its copy) now or when due."""
        stamp_ns = _cdr.stamp_ns(msg)
        origin_ns = self._now_ns() if self.mode == 'realtime' else stamp_ns
        if self._first_origin_ns is None:
            self._first_origin_ns = origin_ns
        fate = self._link.draw((origin_ns - self._first_origin_ns) / 1e9)
        delays_s = [fate.delay_s] if fate.duplicate_delay_s is None else [fate.delay_s,
                                                                          fate.duplicate_delay_s]
        now = []
        with self._lock:
            self.stats.record_received(fate)
            for delay_s in ([] if fate.lost else delays_s):
                delay_ns = interfaces.seconds_to_ns(delay_s)
                held = _Held(due_ns=origin_ns + delay_ns, stamp_ns=stamp_ns,
                             seq=next(self._arrivals), origin_ns=origin_ns, delay_ns=delay_ns,
                             msg=msg)
                release = self._release_on_receipt(held)
                if release is None:
                    heapq.heappush(self._held, held)
                    if self._delivery_thread is not None:
                        self._lock.notify()
                else:
                    now.append((held, *release))
        for held, release_ns, late in now:
            self._deliver(held, release_ns, late)
        if self.mode == 'lockstep':
            self._latest_input_ns = stamp_ns if self._latest_input_ns is None else max(stamp_ns, self._latest_input_ns)
            self._publish_watermark()

    def _scheduled_input(self, source: int):
        """Callback for ``source``'s controls: only those of the periods the schedule gives it, taken
        in stamp order across sources (so that the link model draws as for one input)."""
        def callback(msg: bytes) -> None:
            n = _cdr.stamp_ns(msg) // self.period_ns
            if (predecessor_at(self.input_schedule, n) != source or self._expected_period is None
                    or n < self._expected_period):
                return
            self._waiting[n] = msg
            while self._expected_period is not None and self._expected_period in self._waiting:
                n = self._expected_period
                self._on_input(self._waiting.pop(n))
                self._expected_period = next_in_lane(self.input_schedule, n + 1)
        return callback

    def _release_on_receipt(self, held: _Held) -> tuple[int, bool] | None:
        """``(release time (ns), late)`` if a message just received is to be published at once:
        its delay is 0, or it is already due. None if it must wait."""
        if self.mode == 'realtime':
            now_ns = self._now_ns()
            if held.delay_ns == 0 or held.due_ns <= now_ns:
                return now_ns, held.delay_ns > 0
            return None
        latest, previous = self._latest_tick_ns, self._previous_tick_ns
        if held.delay_ns == 0:
            return (held.due_ns if latest is None else max(held.due_ns, latest)), False
        if latest is not None and held.due_ns <= latest:
            return latest, previous is not None and held.due_ns <= previous
        return None

    def _on_clock(self, msg: bytes) -> None:
        """Lockstep: release, in stamp order, every held message due at or before the tick."""
        tick_ns = _cdr.stamp_ns(msg)
        if self._first_tick_ns is None:
            self._first_tick_ns = tick_ns
        with self._lock:
            self._previous_tick_ns, self._latest_tick_ns = self._latest_tick_ns, tick_ns
            due = []
            while self._held and self._held[0].due_ns <= tick_ns:
                due.append(heapq.heappop(self._held))
        if len(due) > 1:
            due.sort(key=lambda h: (h.stamp_ns, h.seq))  # a copy after its original
        for held in due:
            self._deliver(held, tick_ns, late=False)
        self._publish_watermark()
        if tick_ns >= self._next_stats_tick_ns:
            self._publish_diagnostics()
            self._next_stats_tick_ns = tick_ns + interfaces.seconds_to_ns(self.stats_period_s)

    def _publish_watermark(self) -> None:
        """Lockstep: decide every tick up to min(latest tick, newest control's stamp); for each one at
        which the control the follower needs (stamped tick - theta) has not been published, publish
        a watermark stamped with the tick (with theta_s < 0: at every tick)."""
        if self._latest_tick_ns is None or self._latest_input_ns is None:
            return
        decided_ns = min(self._latest_tick_ns, self._latest_input_ns)
        if self._watermark_ns is None:
            self._watermark_ns = self._first_tick_ns - self.period_ns
        for tick_ns in range(self._watermark_ns + self.period_ns, decided_ns + 1, self.period_ns):
            needed_ns = tick_ns - self.theta_ns
            if self.theta_ns < 0 or (needed_ns >= 0 and needed_ns not in self._published):
                self._output.publish(_cdr.stamped_vector(tick_ns, interfaces.WATERMARK_FRAME, math.nan))
            self._published.discard(needed_ns)
            self._watermark_ns = tick_ns
        if len(self._published) > 256:  # stamps published after the tick that needed them
            self._published = {stamp for stamp in self._published if stamp > self._watermark_ns - self.theta_ns}

    def _deliver_on_time(self) -> None:
        """Realtime delivery thread: publish each held message at its due time, until stopped."""
        while True:
            with self._lock:
                while not self._stopping:
                    if not self._held:
                        self._lock.wait()
                        continue
                    wait_ns = self._held[0].due_ns - self._now_ns()
                    if wait_ns <= 0:
                        break
                    self._lock.wait(wait_ns / 1e9)
                if self._stopping:
                    return
                held = heapq.heappop(self._held)
            self._deliver(held, self._now_ns(), late=False)

    def _deliver(self, held: _Held, release_ns: int, late: bool) -> None:
        """Publish a message released at ``release_ns`` (node clock) and count it."""
        self._output.publish(held.msg)
        if self.mode == 'lockstep':
            self._published.add(held.stamp_ns)
        with self._lock:
            self.stats.record_delivery((release_ns - held.origin_ns) / 1e9, held.delay_ns / 1e9, late,
                                       held.stamp_ns)

    # --- diagnostics ------------------------------------------------------------------------------

    def diagnostic_status(self) -> DiagnosticStatus:
        """The link's status ``platoon/<link_name>`` as published on /diagnostics.

        Besides the statistics it reports how many publishers the relay's ``input`` (and /clock
        in lockstep) and how many subscribers its ``output`` are matched with, at the DDS level:
        whether the link is connected.
        """
        matched = {'input_publishers': sum(sub.get_publisher_count() for sub in self._inputs),
                   'output_subscribers': self._output.get_subscription_count()}
        if self._clock_input is not None:
            matched['clock_publishers'] = self._clock_input.get_publisher_count()
        with self._lock:
            stats = self.stats
            counts = {'received': stats.received, 'delivered': stats.delivered,
                      'dropped': stats.dropped, 'late': stats.late, 'held': len(self._held),
                      **stats.fault_counts()}
            achieved = stats.achieved_delays()
            errors = stats.delivery_errors()
            degraded = stats.degraded
        config = self.link_config
        values = {
            **counts, **matched,
            'delay_mean_s': achieved.mean_s, 'delay_p50_s': achieved.p50_s,
            'delay_p99_s': achieved.p99_s, 'delay_max_s': achieved.max_s,
            'delivery_error_p50_s': errors.p50_s, 'delivery_error_p99_s': errors.p99_s,
            'delivery_error_max_s': errors.max_s,
            'mode': self.mode, 'delay_model': config.delay_model, 'delay_s': config.delay_s,
            'jitter_s': config.jitter_s, 'min_delay_s': config.min_delay_s,
            'max_delay_s': config.max_delay_s, 'loss_probability': config.loss_probability,
            'ge_p_good_to_bad': config.ge_p_good_to_bad, 'ge_p_bad_to_good': config.ge_p_bad_to_good,
            'ge_loss_good': config.ge_loss_good, 'ge_loss_bad': config.ge_loss_bad,
            'spike_probability': config.spike_probability, 'spike_delay_s': config.spike_delay_s,
            'reorder_probability': config.reorder_probability,
            'reorder_delay_s': config.reorder_delay_s,
            'duplicate_probability': config.duplicate_probability,
            'duplicate_delay_s': config.duplicate_delay_s,
            'outages_s': ' '.join(f'[{t1:g}, {t2:g})' for t1, t2 in config.outages_s),
            'seed': self.seed,
        }
        if degraded:
            faults = ''.join(f', {counts[name]} {name.replace("_", " ")}'
                             for name in ('spiked', 'reordered', 'duplicated') if counts[name])
            level, message = (DiagnosticStatus.WARN,
                              f'{counts["dropped"]} dropped, {counts["late"]} late{faults}')
        else:
            level, message = DiagnosticStatus.OK, f'{counts["delivered"]} delivered'
        return DiagnosticStatus(
            level=level, name=f'platoon/{self.link_name}', message=message,
            hardware_id=self.link_name,
            values=[KeyValue(key=key, value=f'{value:.9g}' if isinstance(value, float) else str(value))
                    for key, value in values.items()])

    def _publish_diagnostics_before_ticks(self) -> None:
        if self._latest_tick_ns is None:
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray(status=[self.diagnostic_status()])
        if self.mode == 'lockstep':
            array.header.stamp = interfaces.to_stamp(self._latest_tick_ns or 0)
        else:
            array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    def destroy_node(self) -> None:
        """Stop the realtime delivery thread (held messages are discarded), then destroy."""
        if self._delivery_thread is not None:
            self._stop_delivery_thread()
        super().destroy_node()


def main(args=None) -> int:
    """Run one relay until SIGINT or SIGTERM; exit status 2 (one line on stderr) on a bad parameter."""
    parse_node_args(__doc__, args)
    rclpy.init(args=args)
    return run_nodes(lambda nodes: nodes.append(DelayRelay()), bad_input=ParameterError)


if __name__ == '__main__':
    sys.exit(main())

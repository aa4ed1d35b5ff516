"""
Delay relay: emulates the radio link that carries vehicle k-1's control to vehicle k (Section V).

Subscribes to ``input`` (the launcher remaps it to ``/vehicle_<k-1>/control``) and publishes
every message it does not lose on ``output`` (remapped to ``/vehicle_<k>/predecessor_control``),
both of ``message_type`` (geometry_msgs/msg/AccelStamped by default; TwistStamped for a PATH
follower's leader-speed link, ``/vehicle_0/speed`` to ``/vehicle_<k>/leader_speed``) with
PERIODIC_QOS. A message is published unchanged: its ``header.stamp``, the sender's sample time,
is kept.

For each message the link model (platoon_ros.core.delay, parameters ``delay_model``,
``delay_s``, ``jitter_s``, ``min_delay_s``, ``max_delay_s``, ``loss_probability``, ``seed``)
draws whether it is lost and its delay d, counted from the moment the radio takes the message
(its *origin*): the message is *due* at origin + d on the node's clock. When it is published,
and when a watermark goes out, is the rule of the core link the relay holds
(platoon_ros.core.link: a LockstepLink or a RealtimeLink, whose module docstring states it); the
offline string (platoon_ros.core.network) runs the same LockstepLink, so the two cannot drift.
The node only moves bytes: a message in -> the link -> what it releases out.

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

    At ``pace`` R < 1 (platoon_ros.core.pacing) the origin, the due times and the delays are in
    simulated time, from the wall clock and the run's start on /plant/start_time: a delay d takes
    d / R of wall time (a message that comes before the start is known waits for it, its origin
    the wall time it came).

    Timing is at the mercy of the OS scheduler: where it matters, start the relay under
    ``chrt -f 10`` (ROS launch: ``prefix='chrt -f 10'``; it needs CAP_SYS_NICE or
    RLIMIT_RTPRIO); docs/performance.md has the measurements.
``lockstep`` (sim time, taken from the /clock ticks themselves; no use_sim_time)
    The origin is the message's stamp: a control stamped t_n is sent while the sim clock stands
    at t_n. The relay subscribes to /clock itself; each tick releases, in stamp order, every held
    message due by then (due times round up to the next tick), so two runs with the same seed
    and the same ticks release the same messages at the same ticks. After the releases of a tick
    or of a control, the relay publishes the *watermarks* the link decides: stamped t on
    ``output`` (``frame_id`` ``watermark``, value NaN; platoon_ros.nodes.interfaces) when the
    control the follower needs at t, stamped t - ``theta_s``, has not been released by t (with
    ``theta_s`` < 0: at every tick). On the same topic, from the same writer, it arrives after
    those controls, so the follower learns deterministically that the control will not come in
    time (its degraded modes, platoon_ros.core.follower) instead of waiting for it forever; a
    link that delivers in time sends none. With ``input_schedule`` (lane events) the relay takes
    each period's control from the vehicle the schedule gives (core.link.ScheduledInput).

In both modes a message whose delay is 0 is published on receipt (in lockstep without waiting
for a tick) and is never late. A message due later than theta after its stamp is delivered like
any other, at its due time; what to do with a predecessor control that is missing or arrives
after the follower needed it is the follower's business.

Attacks (``attacks``, empty by default; platoon_ros.core.attack): the relay is then the compromised
link. Each control that reaches it has its value (``linear.x``) forged by the link's
:class:`~platoon_ros.core.attack.Tamper` (seeded from ``seed``) before its fate is drawn, inside
the core link, as the offline string forges it; the other bytes are kept.

Bytes that are not plain little-endian CDR (nodes/_cdr.py) are refused: counted as
``rejected_encoding`` in the status below, the first one logged.

Every ``stats_period_s`` (of wall time in realtime, of tick time in lockstep, and of wall time in
lockstep before the first tick) the relay publishes on /diagnostics a
DiagnosticArray with one status ``platoon/<link_name>``: counts (received, delivered, dropped,
late, held, and per fault: lost_random, lost_burst, lost_outage, spiked, reordered, duplicated,
out_of_order; rejected_encoding), achieved delay mean/p50/p99/max (s) and the configured model;
level OK, WARN once anything was dropped, late, spiked, held back, duplicated or refused.

Invalid parameters end the node at start-up with exit status 2 and one line on stderr naming
the parameter and what was expected. docs/interfaces.md lists parameters, ranges and defaults.
"""
import functools
import math
import re
import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from platoon_ros.core.attack import attack_seed, from_text, Tamper
from platoon_ros.core.delay import link_status_values, LinkConfig, parse_link_status
from platoon_ros.core.lane import schedule_from_flat
from platoon_ros.core.link import LockstepLink, Output, RealtimeLink, ScheduledInput
from platoon_ros.core.pacing import PacedClock
from platoon_ros.core.timing import CLOCK_KEYS, Timing
from platoon_ros.nodes import _cdr, interfaces
from platoon_ros.nodes.membership import READY_POLL_S, RunMembership
from platoon_ros.nodes.parameters import declare, ParameterError, read_settings
from platoon_ros.nodes.spin import parse_node_args, run_nodes
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

NODE_NAME = 'delay_relay'
#: Relative topic names; the launcher remaps them per link.
INPUT = 'input'
OUTPUT = 'output'

#: Upper end of every duration parameter's range (s).
MAX_DURATION_S = 60.0
_VEHICLE_NAMESPACE = re.compile(r'/vehicle_(\d+)')


class DelayRelay(Node):
    """
    The relay of the module docstring: one node per link.

    :attr:`link` is the core link (platoon_ros.core.link: a LockstepLink or a RealtimeLink), the
    rule; the node moves bytes to and from it. Its :attr:`stats` are the link's
    :class:`~platoon_ros.core.delay.LinkStatistics`; read them through :meth:`diagnostic_status`
    (which takes the lock the delivery thread uses) while the node runs.

    :raises ParameterError: if a parameter is invalid.
    """

    def __init__(self, **node_options) -> None:
        """
        Create the delay relay.

        :param node_options: keyword arguments of ``rclpy.node.Node`` (``namespace``,
            ``cli_args``, ``parameter_overrides``...), as the composed runner passes them.
        """
        super().__init__(NODE_NAME, **node_options)
        self._read_parameters()
        self.membership = RunMembership(self)
        forge = _forge(Tamper(self.attacks, attack_seed(self.seed))) if self.attacks else None
        if self.mode == 'lockstep':
            self.link = LockstepLink(self.link_config, self.seed, self.period_ns, self.theta_ns,
                                     forge)
        else:
            self.link = RealtimeLink(self.link_config, self.seed, forge)
        # Guards the link; the realtime delivery thread waits on it.
        self._lock = threading.Condition()
        self._stopping = False

        message_type = interfaces.RELAY_MESSAGE_TYPES[self.message_type]
        self._output = self.create_publisher(message_type, OUTPUT, interfaces.PERIODIC_QOS)
        self._diagnostics = self.create_publisher(
            DiagnosticArray, interfaces.DIAGNOSTICS, interfaces.DIAGNOSTICS_QOS)
        # Controls and ticks are read raw and forwarded as the bytes received (nodes/_cdr.py);
        # bytes that are not little-endian CDR are refused and counted.
        self.rejected = _cdr.Rejections(self.get_logger())
        self._schedule = None
        if not self.input_schedule:
            self._inputs = [
                self.create_subscription(message_type, INPUT,
                                         self.rejected.guard(INPUT, self._on_input),
                                         interfaces.PERIODIC_QOS, raw=True)
            ]
        else:
            self._schedule = ScheduledInput(self.input_schedule, self.period_ns)
            topics = {source: f'{interfaces.vehicle_namespace(source)}/{interfaces.CONTROL}'
                      for source in self._schedule.sources}
            self._inputs = [
                self.create_subscription(
                    message_type, topic,
                    self.rejected.guard(topic, functools.partial(self._on_scheduled_input,
                                                                 source)), interfaces.PERIODIC_QOS,
                    raw=True) for source, topic in topics.items()
            ]
        self._clock_input = None
        self._before_start = []  # paced: (wall ns, stamp ns, bytes) taken before t0 was known
        if not self.clock.known:
            self.create_subscription(Clock, interfaces.START_TIME, self._on_start_time,
                                     interfaces.LATCHED_QOS)
        self._delivery_thread = None
        self._next_stats_tick_ns = 0
        if self.mode == 'lockstep':
            self._clock_input = self.create_subscription(
                Clock, interfaces.CLOCK, self.rejected.guard(interfaces.CLOCK, self._on_clock),
                interfaces.CLOCK_QOS, raw=True)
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
        self._ready_timer = self.create_timer(
            READY_POLL_S, self._announce_when_matched, clock=rclpy.clock.Clock()
        )

    def _announce_when_matched(self) -> None:
        """
        Say that this relay is ready (platoon_ros.nodes.membership) once its inputs are matched.

        The vehicle it feeds says so once it hears the relay's output.
        """
        if all(sub.get_publisher_count() for sub in self._inputs):
            self._ready_timer.cancel()
            self.membership.announce_ready()

    # --- parameters ------------------------------------------------------------------------------

    def _read_parameters(self) -> None:
        """Declare, read and check every parameter; the one place where they are validated."""
        timing = read_settings(self, Timing, keys=CLOCK_KEYS)
        self.mode = timing.mode
        self.clock = PacedClock(timing.pace)
        self.message_type = declare(
            self, 'message_type', 'geometry_msgs/msg/AccelStamped',
            'type of input and output (a header, then the value in linear.x)',
            choices=tuple(interfaces.RELAY_MESSAGE_TYPES))
        self.seed = declare(self, 'seed', 0, 'seed of the link model generator', 0, 2**31 - 1)
        link_name = declare(self, 'link_name', '', 'status name platoon/<link_name> on '
                            '/diagnostics; empty: link_<k-1>_<k> from the namespace /vehicle_<k>')
        self.stats_period_s = declare(self, 'stats_period_s', 1.0, 'period of the /diagnostics '
                                      'status on the node clock (s)', 0.001, 3600.0)
        if self.mode == 'realtime' and self.get_parameter('use_sim_time').value:
            raise ParameterError(
                self.get_name(), 'use_sim_time', 'expected false in realtime mode '
                '(the relay runs on the wall clock), got true')
        # The link's fields, defaults and ranges are core.delay.LinkConfig's, validated as a
        # scenario's links.
        self.link_config = read_settings(self, LinkConfig)
        self.link_name = link_name or self._default_link_name()
        text = declare(
            self, 'attacks', '', 'attacks on the values of the link, '
            'kind,start_s,duration_s,value,lag_s,noise_std_mps2;... (platoon_ros.core.attack); '
            'empty: none')
        try:
            self.attacks = from_text(text, link=1)
        except ValueError as error:
            raise ParameterError(self.get_name(), 'attacks', str(error)) from None
        flat = declare(
            self, 'input_schedule', Parameter.Type.INTEGER_ARRAY, 'lane events (lockstep): the '
            'vehicles whose controls the link carries, [from_period, vehicle, ...]; vehicle -1: '
            'none; '
            'unset: the input topic') or []
        self.period_ns = interfaces.seconds_to_ns(timing.control_period_s)
        try:
            self.input_schedule = schedule_from_flat(flat)
        except ValueError as error:
            raise ParameterError(self.get_name(), 'input_schedule', str(error)) from None
        if flat and self.mode != 'lockstep':
            raise ParameterError(
                self.get_name(), 'input_schedule', 'expected lockstep mode (the schedule is in '
                f'periods of sim time), got mode {self.mode}')
        self.theta_ns = interfaces.seconds_to_ns(
            declare(
                self, 'theta_s', -1.0,
                'lockstep: the delay the follower compensates (s); a watermark goes out at a '
                'tick only when the control stamped tick - theta_s has not been published by '
                'then; < 0: at every tick',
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

    # --- messages --------------------------------------------------------------------------------

    def _now_ns(self) -> int:
        """Return the node clock's time (ns); paced, the simulated time (the start known)."""
        return self.clock.sim_ns(self.get_clock().now().nanoseconds)

    def _on_start_time(self, msg) -> None:
        """Paced: the run's start anchors the clock; take what came before it."""
        with self._lock:
            if self.clock.t0_ns is not None:
                return
            self.clock.t0_ns = interfaces.stamp_ns(msg.clock)
            early, self._before_start = self._before_start, []
            released = [out for wall_ns, stamp_ns, data in early
                        for out in self.link.receive(stamp_ns, self.clock.sim_ns(wall_ns), data)]
            self._lock.notify()
        self._publish(Output(released, []))

    def _on_input(self, msg: bytes) -> None:
        """
        Return a message into the link.

        Publish what it releases at once (and, in lockstep, the watermarks it decides); the rest is
        held.
        """
        self._take(_cdr.stamp_ns(msg), msg)

    def _on_scheduled_input(self, source: int, msg: bytes) -> None:
        """
        Return a control of ``source``.

        Into the link when the lane schedule says so, in stamp order.
        """
        for stamp_ns, data in self._schedule.offer(source, _cdr.stamp_ns(msg), msg):
            self._take(stamp_ns, data)

    def _take(self, stamp_ns: int, msg: bytes) -> None:
        """``msg`` stamped ``stamp_ns`` into the link; publish what comes out at once."""
        with self._lock:
            if self.mode == 'lockstep':
                output = self.link.on_input(stamp_ns, msg)
            elif not self.clock.known:
                self._before_start.append((self.get_clock().now().nanoseconds, stamp_ns, msg))
                return
            else:
                output = Output(self.link.receive(stamp_ns, self._now_ns(), msg), [])
                self._lock.notify()
        self._publish(output)

    def _on_clock(self, msg: bytes) -> None:
        """Lockstep: publish what the tick releases, then the watermarks it decides."""
        tick_ns = _cdr.stamp_ns(msg)
        with self._lock:
            if self._schedule is not None and self._schedule.retargets_at(
                    tick_ns // self.period_ns):
                self.link.drop_held()
            output = self.link.on_tick(tick_ns)
        self._publish(output)
        if tick_ns >= self._next_stats_tick_ns:
            self._publish_diagnostics()
            self._next_stats_tick_ns = tick_ns + interfaces.seconds_to_ns(self.stats_period_s)

    def _publish(self, output: Output) -> None:
        """Return the released messages, then a watermark stamped with each tick that needs one."""
        for data in output.released:
            self._output.publish(data)
        for tick_ns in output.watermarks:
            self._output.publish(_cdr.stamped_vector(tick_ns, interfaces.WATERMARK_FRAME,
                                                     math.nan))

    def _deliver_on_time(self) -> None:
        """
        Realtime delivery thread: publish each held message at its due time, until stopped.

        It publishes under the lock, so that no status counts a delivery not yet published.
        """
        with self._lock:
            while not self._stopping:
                if not self.clock.known:
                    self._lock.wait()
                    continue
                now_ns = self._now_ns()
                for data in self.link.release_due(now_ns):
                    self._output.publish(data)
                due_ns = self.link.next_due_ns()
                wait_s = (None if due_ns is None
                          else self.clock.wall_s((due_ns - self._now_ns()) / 1e9))
                if wait_s is None or wait_s > 0.0:
                    self._lock.wait(wait_s)

    # --- diagnostics -----------------------------------------------------------------------------

    def diagnostic_status(self) -> DiagnosticStatus:
        """
        Return the link's status ``platoon/<link_name>`` as published on /diagnostics.

        Its values are platoon_ros.core.delay.link_status_values: the statistics, how many
        publishers the relay's ``input`` (and /clock in lockstep) and how many subscribers its
        ``output`` are matched with at the DDS level (whether the link is connected), and the
        link's configuration.
        """
        endpoints = {'input_publishers': sum(sub.get_publisher_count() for sub in self._inputs),
                     'output_subscribers': self._output.get_subscription_count()}
        if self._clock_input is not None:
            endpoints['clock_publishers'] = self._clock_input.get_publisher_count()
        with self._lock:
            stats = self.link.stats
            values = link_status_values(stats, self.link_config, held=self.link.held,
                                        mode=self.mode, seed=self.seed,
                                        rejected_encoding=self.rejected.count, endpoints=endpoints)
            degraded = stats.degraded or self.rejected.count > 0
        counts = parse_link_status(values).counts
        if degraded:
            faults = ''.join(f', {counts[name]} {name.replace("_", " ")}'
                             for name in ('spiked', 'reordered', 'duplicated', 'rejected_encoding')
                             if counts[name])
            level, message = (DiagnosticStatus.WARN,
                              f'{counts["dropped"]} dropped, {counts["late"]} late{faults}')
        else:
            level, message = DiagnosticStatus.OK, f'{counts["delivered"]} delivered'
        return DiagnosticStatus(
            level=level, name=f'platoon/{self.link_name}', message=message,
            hardware_id=self.link_name,
            values=[KeyValue(key=key, value=value) for key, value in values.items()])

    @property
    def stats(self):
        """Return the link's LinkStatistics."""
        return self.link.stats

    def _publish_diagnostics_before_ticks(self) -> None:
        if self.link.latest_tick_ns is None:
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        array = DiagnosticArray(status=[self.diagnostic_status()])
        if self.mode == 'lockstep':
            array.header.stamp = interfaces.to_stamp(self.link.latest_tick_ns or 0)
        else:
            array.header.stamp = interfaces.to_stamp(
                self._now_ns() if self.clock.known else self.get_clock().now().nanoseconds)
        self._diagnostics.publish(array)

    def stop(self) -> None:
        """Stop the realtime delivery thread (held messages are discarded); idempotent."""
        if self._delivery_thread is not None:
            self._stop_delivery_thread()

    def destroy_node(self) -> None:
        """Stop (:meth:`stop`: nothing publishes any more), then destroy."""
        self.stop()
        super().destroy_node()


def _forge(tamper):
    """Return the link's ``forge`` of serialized controls: ``linear.x`` through ``tamper``."""
    def forge(stamp_ns, data):
        return _cdr.with_vector_x(data, tamper.value(stamp_ns, _cdr.vector_x(data)))
    return forge


def main(args=None) -> int:
    """
    Run one relay until SIGINT or SIGTERM.

    Exit status 2 (one line on stderr) on a bad parameter.
    """
    parse_node_args(__doc__, args)
    rclpy.init(args=args)
    return run_nodes(lambda nodes: nodes.append(DelayRelay()), bad_input=ParameterError)


if __name__ == '__main__':
    sys.exit(main())

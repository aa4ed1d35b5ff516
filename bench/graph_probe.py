"""
graph_probe: the platoon graph's lockstep message traffic with no control work.

To measure what the messaging design itself costs (wall ms per period, CPU ms per period).

The probe has the real graph's nodes (plant ``/plant``, vehicles ``/vehicle_<k>/vehicle``, relays
``/vehicle_<k>/delay_relay``), topics, message types and QoS (platoon_ros.nodes.interfaces), and
per period the same messages and fan-out:

- the plant publishes /clock (to every relay, twice per relay with ``relay_clock='sim_time'``:
  the relay's own subscription and rclpy's TimeSource), then vehicle by vehicle its ``speed`` and
  for a follower its ``gap`` and ``gap_rate`` (or one merged reading per vehicle, ``readings=1``:
  a TwistStamped ``readings`` with speed, gap and relative speed in ``twist.linear``), then the
  JointState ground truth (no subscriber, as in ``platoon run``);
- each vehicle publishes its ``control`` (to the plant and to its follower's relay) once all its
  readings of the period, and for a follower its predecessor's control of period
  ``n - delay_periods``, are in; it publishes /diagnostics once per second of stamps;
- each relay holds its predecessor's control until the /clock tick ``delay_periods`` periods
  after its stamp, then republishes it on ``predecessor_control`` (the real relay's watermarks go
  out only when a needed control is lost or late: never here); it publishes /diagnostics
  every second of its clock (``relays='none'``: no relays, each follower subscribes to its
  predecessor's ``control`` and waits for period ``n - delay_periods`` itself);
- the plant goes on to period n + 1 once all controls of period n are in (the lockstep handshake)
  and records the wall time ``wall_s`` (s, ``time.time()``) at which that happened, as
  platoon_ros.nodes.plant does, so ``numpy.diff(wall_s)`` is the wall time per period.

Nothing is computed: no dynamics, no control law, no link model; readings and controls carry
the period index. The messaging is the nodes' own, not a copy: topics, types and QoS from
platoon_ros.nodes.interfaces, the CDR bytes packed and read by platoon_ros.nodes._cdr, every
process spun by platoon_ros.nodes.spin.spin (EventsExecutor, every event of 0.1 s per call) and
started in the environment of platoon_ros.graph.ros_env.ros_environment (the shipped Fast DDS
profile config/fastdds_localhost.xml), unless a design variant (:class:`ProbeConfig`) says
otherwise. Latched start-up facts of the real graph
(/plant/start_time, ``model``) are left out; instead every node announces on the latched
/probe/ready once all its endpoints are matched, and the plant starts when every node has, so
that volatile QoS variants lose no message.

Usage (on a ROS domain leased with platoon_ros.graph.domains.allocate_domain_id)::

    python bench/graph_probe.py run [--composed] [--vehicles 6] [--periods 500] [--readings 3]
        [--qos periodic] [--relay-clock own] [--relays nodes] [--messages cdr] [--spin nodes]

prints wall ms per period (median, p90), the real-time factor and CPU ms per period of each
process. ``bench/bench_graph.py`` runs it beside ``platoon run``. The commands ``node`` and
``composed`` are what ``run`` starts: one node per process, or every node in one process.
"""
import argparse
import dataclasses
from dataclasses import dataclass
import math
import os
from pathlib import Path
import signal
import sys
import tempfile
import threading
import time

import numpy as np
from platoon_ros.graph.launcher import Launcher, RunError
from platoon_ros.nodes import _cdr

#: Periods dropped at the start of every measurement (start-up transients).
WARMUP_PERIODS = 20
#: :class:`CpuSampler` reads the processes' CPU time every this many seconds per process
#: (a sample of a 12-process run costs the bench about 5 ms of CPU).
CPU_SAMPLE_PERIOD_S = 0.02
#: How often a node checks whether its endpoints are matched before the start (s, wall).
READY_POLL_S = 0.05
#: Latched topic on which each probe node announces that its endpoints are matched.
READY_TOPIC = '/probe/ready'
#: Topic of the merged reading (``readings=1``), relative to the vehicle's namespace.
MERGED_READING = 'readings'

CHOICES = {
    'readings': (3, 1),
    'qos': ('periodic', 'volatile', 'best_effort'),
    'relay_clock': ('own', 'sim_time'),
    'relays': ('nodes', 'none'),
    'messages': ('cdr', 'fresh', 'reused'),
    'spin': ('nodes', 'spin_once', 'single'),
}


@dataclass(frozen=True)
class ProbeConfig:
    """
    What the probe graph exchanges and how its nodes spin; the defaults are the real graph's.

    :param vehicles: number of vehicles, leader included (followers = relays = vehicles - 1).
    :param periods: number of lockstep periods the plant runs.
    :param period_s: control period (s): the stamp step, as in the scenario.
    :param delay_periods: periods between a control's stamp and the tick that releases it
        (theta / period: 20 for paper_delay).
    :param readings: messages per follower reading and period: 3 (gap, gap_rate, speed, as the
        real graph) or 1 (merged into one TwistStamped).
    :param qos: per-period QoS: ``periodic`` (interfaces.PERIODIC_QOS: reliable, transient local,
        depth 200), ``volatile`` (reliable, volatile, depth 10) or ``best_effort`` (best effort,
        volatile, depth 10: a lost message stalls the lockstep probe; for comparison only).
    :param relay_clock: ``own``: only the relay's /clock subscription (as the real relay);
        ``sim_time``: relays also set use_sim_time, so rclpy's TimeSource subscribes too.
    :param relays: ``nodes``: a relay node per link (the real graph); ``none``: no relays.
    :param messages: ``cdr``: as the real nodes, publishers send the CDR bytes of
        platoon_ros.nodes._cdr, subscriptions are ``raw`` (no conversion to Python messages) and
        a relay forwards the bytes it received; ``fresh``: rclpy message objects, one built per
        publish; ``reused``: one message object per publisher, fields overwritten.
    :param spin: ``nodes``: platoon_ros.nodes.spin.spin (the real nodes: the EventsExecutor runs
        every event of 0.1 s per call); ``spin_once``: EventsExecutor.spin_once(timeout_sec=0.1)
        in a loop (one event per call, what the nodes did before); ``single``: spin() with a
        SingleThreadedExecutor.
    """

    vehicles: int = 6
    periods: int = 500
    period_s: float = 0.01
    delay_periods: int = 20
    readings: int = 3
    qos: str = 'periodic'
    relay_clock: str = 'own'
    relays: str = 'nodes'
    messages: str = 'cdr'
    spin: str = 'nodes'

    def __post_init__(self):
        if self.vehicles < 2:
            raise ValueError(f'vehicles: expected at least 2, got {self.vehicles}')
        if self.periods <= WARMUP_PERIODS + 1:
            raise ValueError(
                f'periods: expected more than {WARMUP_PERIODS + 1}, got {self.periods}')
        if self.delay_periods < 0:
            raise ValueError(f'delay_periods: expected >= 0, got {self.delay_periods}')
        for name, choices in CHOICES.items():
            if getattr(self, name) not in choices:
                raise ValueError(f'{name}: expected one of {choices}, got {getattr(self, name)!r}')

    def to_args(self):
        """Return the command-line options that reproduce this configuration."""
        args = []
        for f in dataclasses.fields(self):
            args += [f'--{f.name.replace("_", "-")}', str(getattr(self, f.name))]
        return args

    def differences(self):
        """``name=value`` of each design field that differs from the real graph's ('' if none)."""
        default = ProbeConfig()
        return ' '.join(f'{f.name}={getattr(self, f.name)}' for f in dataclasses.fields(self)
                        if f.name in CHOICES and getattr(self, f.name) != getattr(default, f.name))


def add_config_arguments(parser):
    """Add one option per :class:`ProbeConfig` field to ``parser``."""
    default = ProbeConfig()
    for f in dataclasses.fields(ProbeConfig):
        value = getattr(default, f.name)
        parser.add_argument(f'--{f.name.replace("_", "-")}', type=type(value), default=value,
                            choices=CHOICES.get(f.name), help=f'default {value}')


def config_from_args(ns):
    """Return the :class:`ProbeConfig` of parsed :func:`add_config_arguments` options."""
    return ProbeConfig(**{f.name: getattr(ns, f.name) for f in dataclasses.fields(ProbeConfig)})


# --- messages: built per publish, reused, or CDR bytes -------------------------------------------

class FreshMessages:
    """
    Builds a new rclpy message for every publish and reads fields from received messages.

    ``stamp`` values are ``builtin_interfaces/Time``.

    :param radiation_type: ``radiation_type`` of the gap readings (sensor_msgs/Range).
    """

    raw = False

    def __init__(self, radiation_type):
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState, Range
        self._time, self._clock, self._joint_state, self._range = Time, Clock, JointState, Range
        self.radiation_type = radiation_type

    def stamp(self, ns):
        return self._time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)

    def stamp_ns(self, stamp):
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    def _new(self, key, msg_type):
        return msg_type()

    def stamped_vector(self, key, msg_type, stamp, frame, x):
        """Return a TwistStamped or AccelStamped with ``x`` in ``linear.x``."""
        msg = self._new(key, msg_type)
        msg.header.stamp, msg.header.frame_id = stamp, frame
        (msg.twist.linear if hasattr(msg, 'twist') else msg.accel.linear).x = x
        return msg

    def range(self, key, stamp, frame, value):  # noqa: A003
        msg = self._range(radiation_type=self.radiation_type, min_range=0.0, max_range=math.inf,
                          range=value)
        msg.header.stamp, msg.header.frame_id = stamp, frame
        return msg

    def clock(self, key, stamp):
        return self._clock(clock=stamp)

    def joint_state(self, key, stamp, names, values):
        msg = self._joint_state(name=names, position=values, velocity=values, effort=values)
        msg.header.stamp = stamp
        return msg

    def header_stamp(self, msg):
        return msg.header.stamp

    def clock_stamp(self, msg):
        return msg.clock

    def twist_x(self, msg):
        return msg.twist.linear.x

    def accel_x(self, msg):
        return msg.accel.linear.x

    def range_value(self, msg):
        return msg.range

    def frame_id(self, msg):
        return msg.header.frame_id


class ReusedMessages(FreshMessages):
    """Like :class:`FreshMessages`, but one message object per ``key`` (publisher), overwritten."""

    def __init__(self, radiation_type):
        super().__init__(radiation_type)
        self._cache = {}

    def _new(self, key, msg_type):
        msg = self._cache.get(key)
        if msg is None:
            msg = self._cache[key] = msg_type()
        return msg

    def range(self, key, stamp, frame, value):  # noqa: A003
        msg = self._cache.get(key)
        if msg is None:
            msg = self._cache[key] = super().range(key, stamp, frame, value)
        msg.header.stamp, msg.range = stamp, value
        return msg

    def clock(self, key, stamp):
        msg = self._new(key, self._clock)
        msg.clock = stamp
        return msg

    def joint_state(self, key, stamp, names, values):
        msg = self._cache.get(key)
        if msg is None:
            msg = self._cache[key] = self._joint_state(name=names)
        msg.header.stamp, msg.position, msg.velocity, msg.effort = stamp, values, values, values
        return msg


class CdrMessages:
    """
    Messages as the nodes' own CDR bytes, read straight from received bytes.

    Publishes the nodes' own CDR bytes and reads fields straight from received bytes (``raw``
    subscriptions) with platoon_ros.nodes._cdr, as the real nodes do. ``stamp`` values are integer
    nanoseconds.

    :param radiation_type: ``radiation_type`` of the gap readings (sensor_msgs/Range).
    """

    raw = True

    def __init__(self, radiation_type):
        self.radiation_type = radiation_type

    def stamp(self, ns):
        return ns

    def stamp_ns(self, stamp):
        return stamp

    def stamped_vector(self, key, msg_type, stamp, frame, x):
        return _cdr.stamped_vector(stamp, frame, x)

    def range(self, key, stamp, frame, value):  # noqa: A003
        return _cdr.range_reading(stamp, frame, self.radiation_type, math.inf, value)

    def clock(self, key, stamp):
        return _cdr.clock(stamp)

    def joint_state(self, key, stamp, names, values):
        return _cdr.joint_state(stamp, tuple(names), values, values, values)

    header_stamp = clock_stamp = staticmethod(_cdr.stamp_ns)
    twist_x = accel_x = staticmethod(_cdr.vector_x)
    range_value = staticmethod(_cdr.range_value)
    frame_id = staticmethod(_cdr.frame_id)


MESSAGE_CODECS = {'fresh': FreshMessages, 'reused': ReusedMessages, 'cdr': CdrMessages}


# --- the nodes (rclpy is imported only in the node processes) ------------------------------------

def _build_nodes(config, roles, output_path):
    """
    Return the probe nodes for ``roles``.

    The probe nodes for ``roles`` (``('plant', 0)``, ``('vehicle', k)``, ``('relay', k)``).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import AccelStamped, TwistStamped
    from platoon_ros.nodes import interfaces as ifc
    from platoon_ros.nodes.plant import LIDAR_RADIATION
    from platoon_ros.nodes.spin import request_shutdown
    from rclpy.clock import Clock as WallClock
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState, Range
    from std_msgs.msg import String

    n_vehicles = config.vehicles
    period_ns = ifc.seconds_to_ns(config.period_s)
    delay_ns = config.delay_periods * period_ns
    diagnostics_every = round(1.0 / config.period_s)
    codec = MESSAGE_CODECS[config.messages](LIDAR_RADIATION)
    raw = codec.raw
    if config.qos == 'periodic':
        periodic = ifc.PERIODIC_QOS
    else:
        reliability = (ReliabilityPolicy.RELIABLE if config.qos == 'volatile'
                       else ReliabilityPolicy.BEST_EFFORT)
        periodic = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=reliability,
                              durability=DurabilityPolicy.VOLATILE)
    with_relays = config.relays == 'nodes'
    clock_readers = (2 if config.relay_clock == 'sim_time' else 1) * (n_vehicles -
                                                                      1) if with_relays else 0

    def diagnostics(name, count):
        status = DiagnosticStatus(name=name, hardware_id=name, message='probe', values=[
            KeyValue(key='period', value=str(count)), KeyValue(key='received', value=str(count))])
        return DiagnosticArray(status=[status])

    class _ProbeNode(Node):
        """
        Start-up common to the probe nodes.

        Announce on READY_TOPIC once every endpoint registered with :meth:`expect` is matched.
        """

        def __init__(self, name, namespace, **kwargs):
            super().__init__(name, namespace=namespace, **kwargs)
            self._ready_pub = self.create_publisher(String, READY_TOPIC, ifc.LATCHED_QOS)
            self._expected = []  # (publisher or subscription, least number of matched endpoints)
            self._ready_timer = self.create_timer(READY_POLL_S, self._announce_when_matched,
                                                  clock=WallClock())

        def expect(self, endpoint, count):
            self._expected.append((endpoint, count))
            return endpoint

        def matched(self):
            def count(endpoint):
                if hasattr(endpoint, 'get_subscription_count'):
                    return endpoint.get_subscription_count()
                return endpoint.get_publisher_count()
            return all(count(endpoint) >= least for endpoint, least in self._expected)

        def _announce_when_matched(self):
            if self.matched():
                self._ready_timer.cancel()
                self._ready_pub.publish(String(data=self.get_fully_qualified_name()))

    class ProbePlant(_ProbeNode):
        """
        Publishes a period's /clock, ground truth and readings.

        The next period once all controls are in.
        """

        def __init__(self):
            super().__init__('plant', '/')
            ns = [ifc.vehicle_namespace(k) for k in range(n_vehicles)]
            if config.readings == 3:
                self._speed = [
                    self.expect(self.create_publisher(TwistStamped, f'{s}/{ifc.SPEED}', periodic),
                                1) for s in ns
                ]
                self._gap = [
                    self.expect(self.create_publisher(Range, f'{s}/{ifc.GAP}', periodic), 1)
                    for s in ns[1:]
                ]
                self._rate = [
                    self.expect(
                        self.create_publisher(TwistStamped, f'{s}/{ifc.GAP_RATE}', periodic), 1)
                    for s in ns[1:]
                ]
            else:
                self._merged = [
                    self.expect(
                        self.create_publisher(TwistStamped, f'{s}/{MERGED_READING}', periodic), 1)
                    for s in ns
                ]
            for s in ns:
                self.expect(
                    self.create_subscription(AccelStamped, f'{s}/{ifc.CONTROL}', self._on_control,
                                             periodic, raw=raw), 1)
            self._truth = self.create_publisher(JointState, ifc.GROUND_TRUTH, periodic)
            self._clock = self.expect(self.create_publisher(Clock, ifc.CLOCK, ifc.CLOCK_QOS),
                                      clock_readers)
            self._expected_ready = {f'{s}/vehicle' for s in ns}
            if with_relays:
                self._expected_ready |= {f'{s}/delay_relay' for s in ns[1:]}
            self._ready = set()
            # One sample per node: a reader of depth 1 would keep only the last one that arrived.
            ready_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                                   depth=len(self._expected_ready),
                                   reliability=ReliabilityPolicy.RELIABLE,
                                   durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.create_subscription(String, READY_TOPIC, lambda msg: self._ready.add(msg.data),
                                     ready_qos)
            self._names = [f'vehicle_{k}' for k in range(n_vehicles)]
            self._frames = [f'vehicle_{k}/lidar' for k in range(n_vehicles)]
            self.period = None
            self._controls_in = 0
            self.wall_s = []

        def _announce_when_matched(self):
            if self._ready >= self._expected_ready and self.matched():
                self._ready_timer.cancel()
                self.get_logger().info(f'probe starts: {config}')
                self.period = 0
                self._publish_period()

        def _publish_period(self):
            stamp = codec.stamp(self.period * period_ns)
            value = float(self.period)
            self._clock.publish(codec.clock(self._clock, stamp))
            if config.readings == 1:
                for k, pub in enumerate(self._merged):
                    pub.publish(
                        codec.stamped_vector(pub, TwistStamped, stamp, self._names[k], value))
            else:  # vehicle by vehicle, as the plant node
                for k, pub in enumerate(self._speed):
                    pub.publish(
                        codec.stamped_vector(pub, TwistStamped, stamp, self._names[k], value))
                    if k == 0:
                        continue
                    gap_pub, rate_pub, frame = self._gap[k - 1], self._rate[k - 1], self._frames[k]
                    gap_pub.publish(codec.range(gap_pub, stamp, frame, value))
                    rate_pub.publish(
                        codec.stamped_vector(rate_pub, TwistStamped, stamp, frame, value))
            self._truth.publish(
                codec.joint_state(self._truth, stamp, self._names, [value] * n_vehicles))

        def _on_control(self, msg):
            codec.accel_x(msg)
            if self.period is None or codec.stamp_ns(
                    codec.header_stamp(msg)) != self.period * period_ns:
                return
            self._controls_in += 1
            if self._controls_in < n_vehicles:
                return
            self._controls_in = 0
            self.wall_s.append(time.time())
            self.period += 1
            if self.period == config.periods:
                np.savez(output_path, wall_s=np.array(self.wall_s), period_s=config.period_s,
                         config=repr(config))
                request_shutdown(self.context)
                return
            self._publish_period()

    class ProbeVehicle(_ProbeNode):
        """
        A probe vehicle: publishes ``control`` for period n once its inputs of n are in.

        Publishes ``control`` for period n once its readings of n (and, for a follower, the
        predecessor's control of n - delay_periods) are in.
        """

        def __init__(self, k):
            super().__init__('vehicle', ifc.vehicle_namespace(k))
            self.index = k
            self._frame = f'vehicle_{k}'
            self._control = self.expect(self.create_publisher(AccelStamped, ifc.CONTROL, periodic),
                                        2 if k < n_vehicles - 1 else 1)
            self._diag = self.create_publisher(DiagnosticArray, ifc.DIAGNOSTICS,
                                               ifc.DIAGNOSTICS_QOS)
            if config.readings == 1:
                topics = [(TwistStamped, MERGED_READING, codec.twist_x)]
            elif k == 0:
                topics = [(TwistStamped, ifc.SPEED, codec.twist_x)]
            else:
                topics = [(TwistStamped, ifc.SPEED, codec.twist_x),
                          (Range, ifc.GAP, codec.range_value),
                          (TwistStamped, ifc.GAP_RATE, codec.twist_x)]
            for msg_type, topic, read in topics:
                self.expect(
                    self.create_subscription(msg_type, topic, self._reading_callback(read),
                                             periodic, raw=raw), 1)
            self._readings_per_period = len(topics)
            if k > 0:
                source = (ifc.PREDECESSOR_CONTROL
                          if with_relays else f'{ifc.vehicle_namespace(k - 1)}/{ifc.CONTROL}')
                self.expect(
                    self.create_subscription(AccelStamped, source, self._on_predecessor_control,
                                             periodic, raw=raw), 1)
            self._pending = {}         # period -> [readings in, stamp]
            self._predecessor = set()  # periods of the predecessor's controls that are in
            self._next = 0

        def _reading_callback(self, read):
            def callback(msg):
                read(msg)
                stamp = codec.header_stamp(msg)
                entry = self._pending.setdefault(codec.stamp_ns(stamp) // period_ns, [0, stamp])
                entry[0] += 1
                self._advance()
            return callback

        def _on_predecessor_control(self, msg):
            if codec.frame_id(msg) == ifc.WATERMARK_FRAME:
                return
            codec.accel_x(msg)
            self._predecessor.add(codec.stamp_ns(codec.header_stamp(msg)) // period_ns)
            self._advance()

        def _advance(self):
            while True:
                n = self._next
                entry = self._pending.get(n)
                if entry is None or entry[0] < self._readings_per_period:
                    return
                needed = n - config.delay_periods
                if self.index > 0 and needed >= 0 and needed not in self._predecessor:
                    return
                self._predecessor.discard(needed)
                del self._pending[n]
                self._control.publish(
                    codec.stamped_vector(self._control, AccelStamped, entry[1], self._frame,
                                         float(n)))
                if n % diagnostics_every == 0:
                    self._diag.publish(diagnostics(f'platoon/vehicle_{self.index}', n))
                self._next = n + 1

    class ProbeRelay(_ProbeNode):
        """
        Holds ``/vehicle_<k-1>/control`` until the tick delay_periods after its stamp.

        Then republishes it on ``/vehicle_<k>/predecessor_control``.
        """

        def __init__(self, k):
            overrides = [Parameter('use_sim_time', value=config.relay_clock == 'sim_time')]
            super().__init__('delay_relay', ifc.vehicle_namespace(k),
                             parameter_overrides=overrides)
            self._output = self.expect(
                self.create_publisher(AccelStamped,
                                      f'{ifc.vehicle_namespace(k)}/{ifc.PREDECESSOR_CONTROL}',
                                      periodic), 1)
            self.expect(
                self.create_subscription(AccelStamped,
                                         f'{ifc.vehicle_namespace(k - 1)}/{ifc.CONTROL}',
                                         self._on_input, periodic, raw=raw), 1)
            self.expect(
                self.create_subscription(Clock, ifc.CLOCK, self._on_clock, ifc.CLOCK_QOS, raw=raw),
                1)
            self._diag = self.create_publisher(DiagnosticArray, ifc.DIAGNOSTICS,
                                               ifc.DIAGNOSTICS_QOS)
            self._held = []  # (due ns, message) in arrival order, which is stamp order
            self._released = 0
            name = f'platoon/link_{k - 1}_{k}'
            self.create_timer(1.0, lambda: self._diag.publish(diagnostics(name, self._released)))

        def _on_input(self, msg):
            stamp = codec.header_stamp(msg)
            if delay_ns == 0:
                self._output.publish(msg)
                self._released += 1
            else:
                self._held.append((codec.stamp_ns(stamp) + delay_ns, msg))

        def _on_clock(self, msg):
            tick_ns = codec.stamp_ns(codec.clock_stamp(msg))
            due = 0
            while due < len(self._held) and self._held[due][0] <= tick_ns:
                self._output.publish(self._held[due][1])
                due += 1
            del self._held[:due]
            self._released += due

    classes = {'plant': lambda k: ProbePlant(), 'vehicle': ProbeVehicle, 'relay': ProbeRelay}
    return [classes[role](k) for role, k in roles]


def all_roles(config):
    """Every node of the probe graph as ``(role, index)``, plant first."""
    roles = [('plant', 0)]
    for k in range(config.vehicles):
        roles.append(('vehicle', k))
        if k > 0 and config.relays == 'nodes':
            roles.append(('relay', k))
    return roles


def _spin(nodes, config):
    """Spin ``nodes`` as ``config.spin`` says until their context is shut down."""
    from platoon_ros.nodes.spin import spin
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    if config.spin == 'nodes':
        spin(nodes)
        return
    if config.spin == 'single':
        spin(nodes, executor=SingleThreadedExecutor(context=nodes[0].context))
        return
    context = nodes[0].context
    executor = EventsExecutor(context=context)
    for node in nodes:
        executor.add_node(node)
    try:
        while context.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()


def node_main(config, roles, output_path):
    """Run the probe nodes ``roles`` in this process until the plant ends the run or SIGINT."""
    import rclpy
    rclpy.init()
    nodes = _build_nodes(config, roles, output_path)
    try:
        _spin(nodes, config)
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


# --- running and measuring -----------------------------------------------------------------------

def process_cpu_ns(pid):
    """
    CPU time (ns) that process ``pid`` has used so far.

    Summed over its live threads (``/proc/<pid>/task/*/schedstat``); None if the process is gone.
    """
    total = 0
    try:
        tasks = os.listdir(f'/proc/{pid}/task')
    except FileNotFoundError:
        return None
    for tid in tasks:
        try:
            with open(f'/proc/{pid}/task/{tid}/schedstat') as f:
                total += int(f.read().split()[0])
        except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
            pass
    return total


class CpuSampler:
    """
    Samples the CPU time of a launcher's processes in a thread.

    Every :data:`CPU_SAMPLE_PERIOD_S` times the number of processes.

    :attr:`samples` is a list of ``(wall time s, {process name: CPU ns})``; use it as a context
    manager around the run, then :func:`cpu_per_period`.
    """

    def __init__(self, processes):
        """
        Create the cpu sampler.

        :param processes: name -> ``subprocess.Popen`` (a live dict, read at every sample).
        """
        self.processes = processes
        self.samples = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='cpu_sampler', daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        return False

    def _run(self):
        while not self._stop.wait(CPU_SAMPLE_PERIOD_S * max(1, len(self.processes))):
            now = time.time()
            cpu = {name: process_cpu_ns(proc.pid) for name, proc in list(self.processes.items())}
            self.samples.append((now, {name: ns for name, ns in cpu.items() if ns is not None}))


def cpu_per_period(samples, wall_s, first=WARMUP_PERIODS):
    """
    CPU ms per period of each process while periods ``first..`` ran.

    Takes the first and the last sample taken while they ran, and the number of periods that went
    by between them (interpolated on ``wall_s``, the wall time at which each period ended).

    :return: process name -> CPU ms per period; empty if fewer than two samples fall inside.
    """
    wall_s = np.asarray(wall_s)
    inside = [(t, cpu) for t, cpu in samples if wall_s[first] <= t <= wall_s[-1]]
    if len(inside) < 2:
        return {}
    (t0, cpu0), (t1, cpu1) = inside[0], inside[-1]
    index = np.arange(len(wall_s))
    periods = np.interp(t1, wall_s, index) - np.interp(t0, wall_s, index)
    if periods <= 0:
        return {}
    return {name: (cpu1[name] - cpu0[name]) * 1e-6 / periods for name in cpu1 if name in cpu0}


@dataclass
class Timing:
    """
    Wall time per period of one lockstep run (from the plant's ``wall_s``).

    And CPU per period.
    """

    wall_ms: np.ndarray   # wall ms per period, warm-up dropped
    period_s: float
    cpu_ms: dict          # process name -> CPU ms per period

    @property
    def median_ms(self):
        return float(np.median(self.wall_ms))

    @property
    def p90_ms(self):
        return float(np.percentile(self.wall_ms, 90))

    @property
    def realtime_factor(self):
        """Sim time / wall time over the measured periods."""
        return self.period_s * 1e3 * len(self.wall_ms) / float(np.sum(self.wall_ms))

    @property
    def cpu_total_ms(self):
        """CPU ms per period of all processes; NaN if the run was too short to sample."""
        return float(sum(self.cpu_ms.values())) if self.cpu_ms else float('nan')


def timing_from_wall(wall_s, period_s, samples, first=WARMUP_PERIODS):
    """
    Return a :class:`Timing` from the wall time at which each period ended.

    A :class:`Timing` from the wall time at which each period ended (s) and CPU samples.
    """
    wall_s = np.asarray(wall_s, dtype=float)
    if len(wall_s) < first + 2:
        raise RunError(f'only {len(wall_s)} periods ran, need more than {first + 1} to measure')
    return Timing(np.diff(wall_s[first:]) * 1e3, period_s, cpu_per_period(samples, wall_s, first))


class ProbeLauncher(Launcher):
    """
    The probe graph as OS processes: one per node, or one for all with ``composed``.

    Stopping, logs and failure checks are platoon_ros.graph.launcher.Launcher's; the process that
    runs the plant is named ``plant`` (or ``composed``).
    """

    def __init__(self, config, env, run_dir, composed=False):
        """
        Create the probe launcher.

        :param config: the :class:`ProbeConfig`.
        :param env: children's environment (platoon_ros.graph.ros_env.ros_environment).
        :param run_dir: directory for the logs and the plant's ``probe_timing.npz``.
        :param composed: all nodes in one process.
        """
        run_dir = Path(run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        super().__init__([], env, run_dir, containers=int(composed))
        self.config = config
        self.output_path = run_dir / 'probe_timing.npz'
        self.plant = 'composed' if composed else 'plant'

    def start(self):
        base = [sys.executable, str(Path(__file__).resolve())]
        options = self.config.to_args() + ['--output', str(self.output_path)]
        if self.composed:
            self._spawn('composed', base + ['composed'] + options)
            return
        for role, k in all_roles(self.config):
            name = 'plant' if role == 'plant' else f'{role}_{k}'
            self._spawn(name, base + ['node', '--role', role, '--index', str(k)] + options)


def run_probe(config, env, run_dir, composed=False, timeout_s=120.0):
    """
    Run the probe graph once and return its :class:`Timing`; every process is stopped on return.

    :param env: children's environment on a leased domain (platoon_ros.graph.ros_env).
    :raises RunError: if a process fails or the run does not end within ``timeout_s`` (s, wall).
    """
    with ProbeLauncher(config, env, run_dir,
                       composed) as launcher, CpuSampler(launcher.processes) as sampler:
        status = launcher.wait(launcher.plant, timeout_s)
        if status != 0:
            raise RunError(
                'the probe plant exited with status '
                f'{status}:\n{launcher.log_tail(launcher.plant)}'
            )
    with np.load(launcher.output_path) as out:
        return timing_from_wall(out['wall_s'], float(out['period_s']), sampler.samples)


def stop_on_termination():
    """
    Make SIGTERM and SIGHUP raise KeyboardInterrupt.

    So that the launchers' ``with`` blocks stop every process they started (as ``platoon run``
    does).
    """
    def interrupt(signum, frame):
        raise KeyboardInterrupt(signal.Signals(signum).name)
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, interrupt)


def _run_command(ns):
    """``run``: the probe on a leased domain; prints its timing."""
    from platoon_ros.graph.domains import allocate_domain_id
    from platoon_ros.graph.ros_env import ros_environment
    stop_on_termination()
    config = config_from_args(ns)
    run_dir = Path(ns.run_dir) if ns.run_dir else Path(tempfile.mkdtemp(prefix='graph_probe_'))
    with allocate_domain_id() as lease:
        timing = run_probe(config, ros_environment(lease.domain_id), run_dir, ns.composed)
    layout = 'composed' if ns.composed else 'one process per node'
    print(f'graph probe, {layout}: {config}')
    print(f'wall per period: median {timing.median_ms:.2f} ms, p90 {timing.p90_ms:.2f} ms, '
          f'real-time factor {timing.realtime_factor:.2f} ({len(timing.wall_ms)} periods)')
    print(f'CPU per period: {timing.cpu_total_ms:.2f} ms in total; ' +
          ', '.join(f'{name} {ms:.2f}' for name, ms in sorted(timing.cpu_ms.items())))
    print(f'logs in {run_dir / "logs"}')
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run',
                         help='run the probe graph on a leased ROS domain and print its timing')
    run.add_argument('--composed', action='store_true', help='all nodes in one process')
    run.add_argument('--run-dir', help='keep logs and the timing here (default: a new temp dir)')
    node = sub.add_parser('node', help='one probe node (started by run)')
    node.add_argument('--role', choices=('plant', 'vehicle', 'relay'), required=True)
    node.add_argument('--index', type=int, default=0,
                      help='vehicle index k (relay k links k-1 to k)')
    composed = sub.add_parser('composed', help='every probe node in this process (started by run)')
    for p in (run, node, composed):
        add_config_arguments(p)
    for p in (node, composed):
        p.add_argument('--output', required=True, help='where the plant writes wall_s (.npz)')
    ns = parser.parse_args(argv)
    if ns.command == 'run':
        return _run_command(ns)
    config = config_from_args(ns)
    roles = all_roles(config) if ns.command == 'composed' else [(ns.role, ns.index)]
    node_main(config, roles, ns.output)
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
cacc: a constant-time-headway CACC as one vehicle of a platoon_ros run.

Written from platoon_ros's docs/controller_contract.md only (rclpy and common_interfaces). The law
is a constant-time-headway CACC: with the spacing error ``e = gap - (r + h*v)`` and its rate
``de/dt = (v_{k-1} - v) - h*a`` (``a`` the own acceleration, from successive speed readings),
the desired acceleration is

    a_des = a_{k-1}(t - theta) + kp*e + kd*de/dt

where ``a_{k-1}`` is the predecessor's acceleration, ``u_{k-1} + f_{k-1}(v_{k-1})``, from its
communicated control and model. The command cancels the own resistance: ``u = a_des - f_k(v)``.
A predecessor control that is missing (its watermark came in lockstep; half a period passed in
realtime) is held at the newest one received before it. In realtime it follows the contract's
skip-ahead rule (a period whose readings are lost is given up once a later one's are in; a node
started late joins at the current period), publishes nothing after the run's last period
(``duration_s``), and shuts down in the contract's order, in bounded time: a signal only asks
for the end, then its timers stop, then the node and the context go, within
``TEARDOWN_TIMEOUT_S`` or the process leaves without them.

Start it with the command line ``platoon run SCENARIO --external K`` prints, or let ``platoon
check -- ros2 run platoon_cacc cacc`` start it.
"""
import math
import os
import signal
import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped
from rcl_interfaces.msg import ParameterDescriptor
import rclpy
from rclpy.clock import Clock as WallClock
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile
from rclpy.qos import ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

GRAVITY_MPS2 = 9.81
# The contract's QoS profiles.
_RELIABLE, _LOCAL = ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL
PERIODIC = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=_RELIABLE,
                      durability=_LOCAL)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=_RELIABLE,
                     durability=_LOCAL)
RUN = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=_RELIABLE,
                 durability=_LOCAL, liveliness=LivelinessPolicy.AUTOMATIC,
                 liveliness_lease_duration=Duration(seconds=3.0))
READY = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=_RELIABLE, durability=_LOCAL)
DIAGNOSTICS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=_RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
WATERMARK = 'watermark'
REFUSED_STATUS = 4
JOIN_TIMEOUT_S = 20.0  # how long to wait for the own run on /platoon/run, by default (s, wall)
JOIN_LATE_S = 0.5  # realtime: a node started this long after t0 joins at the current period (s)
STOP_CHECK_S = 0.1  # how often the spin looks at the signals received (s, wall)
TEARDOWN_TIMEOUT_S = 5.0  # the deadline of destroying the node and the context (s, wall)
#: The signals received (SIGINT, SIGTERM): each only asks the node to end.
STOP_REQUESTED = []


def stamp_ns(stamp):
    """Return the integer nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def resistance(v_mps, gamma, drag):
    """Return f(v) = -gamma*g - drag*v*|v| (m/s^2), the contract's vehicle model."""
    return -(gamma * GRAVITY_MPS2 + drag * (v_mps * abs(v_mps)))


class CaccNode(Node):
    """One follower driven by the CACC (module docstring)."""

    def __init__(self):
        super().__init__('vehicle')
        self.run_id = self._param('run_id', '', 'the run this node belongs to')
        self.index = self._param('index', 1, 'position in the string')
        self.mode = self._param('mode', 'lockstep', 'lockstep or realtime')
        self.period_s = self._param('control_period_s', 0.01, 'control period (s)')
        theta_s = self._param('theta_s', 0.0, 'communication delay (s)')
        self.gamma = self._param('gamma', 0.011, 'own rolling resistance (-)')
        self.drag = self._param('drag', 0.463, 'own air drag (1/m)')
        self.headway_s = self._param('cacc.headway_s', 0.5, 'time headway h (s)')
        self.standstill_m = self._param('cacc.standstill_m', 2.0, 'standstill distance r (m)')
        self.kp = self._param('cacc.kp', 1.0, 'spacing-error gain kp (1/s^2)')
        self.kd = self._param('cacc.kd', 2.0, 'spacing-error-rate gain kd (1/s)')
        duration_s = self._param('duration_s', 0.0, "the run's length (s); 0: not known")
        self.join_timeout_s = self._param('join_timeout_s', JOIN_TIMEOUT_S,
                                          'how long to wait for the own run (s)')
        self.period_ns = round(self.period_s * 1e9)
        # the run's last period: no control after it (None: not known)
        self.last_period = round(duration_s / self.period_s) - 1 if duration_s > 0 else None
        self.delay_periods = round(theta_s / self.period_s)
        self.t0_ns = None
        self.next_period = 0
        self.readings = {}        # stamp (ns) -> {'gap', 'rate', 'speed'}
        self.samples = {}         # period -> predecessor control (m/s^2)
        self.held_u = 0.0         # the newest predecessor control used (m/s^2)
        self.watermark_ns = -1
        self.last_speed = None    # the speed reading of the period before (m/s)
        self.predecessor = None   # (gamma, drag)
        self.joined = False
        self.ready_sent = False
        self.held_periods = 0
        self.skipped_periods = 0  # realtime: periods given up, their readings lost
        self.done = False
        self.finished = Future()  # done once the node leaves (the spin returns)
        self.exit_code = 0
        self.wait_timer = None
        self.control_pub = self.create_publisher(AccelStamped, 'control', PERIODIC)
        self.model_pub = self.create_publisher(Float64MultiArray, 'model', LATCHED)
        self.model_pub.publish(Float64MultiArray(
            layout=MultiArrayLayout(
                dim=[MultiArrayDimension(label='gamma,drag', size=2, stride=2)]),
            data=[float(self.gamma), float(self.drag)]))
        self.ready_pub = self.create_publisher(KeyValue, '/platoon/ready', READY)
        self.diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS)
        self.create_subscription(Range, 'gap', self.on_gap, PERIODIC)
        self.create_subscription(TwistStamped, 'gap_rate', self.on_gap_rate, PERIODIC)
        self.create_subscription(TwistStamped, 'speed', self.on_speed, PERIODIC)
        self.create_subscription(AccelStamped, 'predecessor_control', self.on_sample, PERIODIC)
        self.create_subscription(Float64MultiArray, 'predecessor_model', self.on_model, LATCHED)
        self.create_subscription(Clock, '/plant/start_time', self.on_start_time, LATCHED)
        self.create_subscription(KeyValue, '/platoon/run', self.on_run, RUN,
                                 event_callbacks=SubscriptionEventCallbacks(
                                     liveliness=self.on_run_liveliness))
        self.join_timer = self.create_timer(self.join_timeout_s, self.join_timed_out)
        # wakes the spin so that a signal (a Python handler) is seen within STOP_CHECK_S
        self.create_timer(STOP_CHECK_S, self.check_stop, clock=WallClock())

    def _param(self, name, default, description):
        return self.declare_parameter(
            name, default, ParameterDescriptor(description=description)).value

    # --- membership: the run this node belongs to --------------------------------------------
    def on_run(self, msg):
        if msg.key == self.run_id and msg.value == 'ended':
            self.leave(0, 'the run ended')
        elif msg.key == self.run_id:
            self.joined = True
            self.announce_ready()
        elif not self.joined and msg.value == 'running':
            self.leave(REFUSED_STATUS, f'/platoon/run announces run {msg.key}, not mine '
                                       f'({self.run_id}): not taking part')

    def join_timed_out(self):
        self.destroy_timer(self.join_timer)
        if not self.joined:
            self.leave(REFUSED_STATUS, f'run {self.run_id} was not announced on /platoon/run '
                                       f'within {self.join_timeout_s:g} s: not taking part')

    def on_run_liveliness(self, info):
        if info.alive_count == 0 and self.joined:
            self.leave(0, 'platoon run is gone')

    def leave(self, status, reason):
        if self.done:
            return
        (self.get_logger().error if status else self.get_logger().info)(f'leaving: {reason}')
        self.exit_code, self.done = status, True
        self.finished.set_result(status)

    def check_stop(self):
        if STOP_REQUESTED:
            self.leave(0, f'signal {signal.Signals(STOP_REQUESTED[0]).name}')

    def announce_ready(self):
        if self.joined and self.predecessor is not None and not self.ready_sent:
            self.ready_sent = True
            self.ready_pub.publish(KeyValue(key=self.get_fully_qualified_name(),
                                            value=self.run_id))

    # --- inputs ------------------------------------------------------------------------------
    def on_model(self, msg):
        if len(msg.data) == 2 and all(math.isfinite(x) and x >= 0.0 for x in msg.data):
            self.predecessor = (msg.data[0], msg.data[1])
            self.announce_ready()
            self.advance()

    def on_start_time(self, msg):
        if self.t0_ns is None:
            self.t0_ns = stamp_ns(msg.clock)
            late_ns = WallClock().now().nanoseconds - self.t0_ns
            if self.mode == 'realtime' and late_ns > JOIN_LATE_S * 1e9:
                self.skip_to(late_ns // self.period_ns)  # join at the current period
            self.advance()

    def on_gap(self, msg):
        self.add_reading(msg.header.stamp, 'gap', msg.range)

    def on_gap_rate(self, msg):
        self.add_reading(msg.header.stamp, 'rate', msg.twist.linear.x)

    def on_speed(self, msg):
        self.add_reading(msg.header.stamp, 'speed', msg.twist.linear.x)

    def add_reading(self, stamp, key, value):
        stamp = stamp_ns(stamp)
        stale = self.t0_ns is not None and stamp < self.t0_ns + self.next_period * self.period_ns
        if math.isfinite(value) and not stale:
            self.readings.setdefault(stamp, {}).setdefault(key, value)
        self.advance()

    def on_sample(self, msg):
        stamp = stamp_ns(msg.header.stamp)
        if msg.header.frame_id == WATERMARK:
            self.watermark_ns = max(self.watermark_ns, stamp)
        elif self.t0_ns is not None and (stamp - self.t0_ns) % self.period_ns == 0 \
                and math.isfinite(msg.accel.linear.x):
            self.samples[(stamp - self.t0_ns) // self.period_ns] = msg.accel.linear.x
        self.advance()

    # --- one control per period --------------------------------------------------------------
    def advance(self, give_up=False):
        """Compute every period whose readings are in, in order, each once."""
        while self.t0_ns is not None and self.predecessor is not None and not self.done:
            n = self.next_period
            if self.last_period is not None and n > self.last_period:
                return  # the run is over: nothing after its last period
            t_n = self.t0_ns + n * self.period_ns
            readings = self.readings.get(t_n, {})
            if len(readings) < 3:
                complete = [t for t, r in self.readings.items() if t > t_n and len(r) == 3]
                if self.mode == 'realtime' and complete:
                    # the skip-ahead rule: a later period is in, this one's readings are lost
                    self.skip_to((min(complete) - self.t0_ns) // self.period_ns)
                    continue
                return
            needed = n - self.delay_periods
            if needed >= 0 and needed not in self.samples and not give_up:
                if self.mode == 'lockstep' and self.watermark_ns < t_n:
                    return  # it may still come: wait for it or for its watermark
                if self.mode == 'realtime':
                    if self.wait_timer is None:
                        self.wait_timer = self.create_timer(0.5 * self.period_s, self.wait_over)
                    return
            if self.wait_timer is not None:
                self.destroy_timer(self.wait_timer)
                self.wait_timer = None
            give_up = False
            del self.readings[t_n]
            if needed >= 0:
                self.take_sample(needed)
            u = self.control(readings['gap'], readings['rate'], readings['speed'])
            self.next_period = n + 1
            self.publish(t_n, u if math.isfinite(u) else -5.0)
            if n % round(1.0 / self.period_s) == 0:
                self.publish_status(t_n, u)

    def skip_to(self, n):
        """Realtime: give up the periods before n (their readings are lost or in the past)."""
        if n <= self.next_period:
            return
        self.skipped_periods += n - self.next_period
        self.next_period = n
        first_ns = self.t0_ns + n * self.period_ns
        for stamp in [t for t in self.readings if t < first_ns]:
            del self.readings[stamp]
        if self.wait_timer is not None:
            self.destroy_timer(self.wait_timer)
            self.wait_timer = None

    def take_sample(self, needed):
        """
        Use the predecessor control of period ``needed``, or hold the newest one before it.

        A held period is counted; samples of earlier periods are dropped.
        """
        if needed not in self.samples:
            self.held_periods += 1
        older = [p for p in self.samples if p <= needed]
        if older:
            self.held_u = self.samples[max(older)]
        for p in older:
            del self.samples[p]

    def wait_over(self):
        self.destroy_timer(self.wait_timer)
        self.wait_timer = None
        self.advance(give_up=True)

    def control(self, gap_m, rate_mps, speed_mps):
        """Compute the period's command u_k (m/s^2): the CACC's acceleration, resistance undone."""
        a_pred = self.held_u + resistance(speed_mps + rate_mps, *self.predecessor)
        accel = 0.0 if self.last_speed is None else (speed_mps - self.last_speed) / self.period_s
        self.last_speed = speed_mps
        error = gap_m - (self.standstill_m + self.headway_s * speed_mps)
        error_rate = rate_mps - self.headway_s * accel
        a_des = a_pred + self.kp * error + self.kd * error_rate
        return a_des - resistance(speed_mps, self.gamma, self.drag)

    def publish(self, t_ns, u):
        msg = AccelStamped()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        msg.header.frame_id = f'vehicle_{self.index}'
        msg.accel.linear.x = float(u)
        self.control_pub.publish(msg)

    def publish_status(self, t_ns, u):
        status = DiagnosticStatus(name=f'platoon/vehicle_{self.index}', message='cacc',
                                  hardware_id=f'vehicle_{self.index}', values=[
                                      KeyValue(key='mode', value='cooperative'),
                                      KeyValue(key='predecessor_held',
                                               value=str(self.held_periods)),
                                      KeyValue(key='predecessor_autonomous', value='0'),
                                      KeyValue(key='skipped_periods',
                                               value=str(self.skipped_periods)),
                                      KeyValue(key='control_mps2', value=str(u))])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)
        self.diag_pub.publish(msg)


def main(args=None):
    """
    Spin until the run ends or a signal; exit status 4 if the node refused a run not its own.

    The contract's shutdown: SIGINT and SIGTERM only ask for the end (rclpy's own handlers are
    off, so the context is not shut down under a running callback); once the spin has returned the
    timers stop, then the node is destroyed and the context shut down, within TEARDOWN_TIMEOUT_S:
    a DDS teardown that does not return is left behind (flush, ``os._exit`` with the status).
    """
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda signum, frame: STOP_REQUESTED.append(signum))
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node, code = None, 0
    try:
        node = CaccNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin_until_future_complete(node.finished)
        code = node.exit_code
        executor.shutdown()
    except ExternalShutdownException:
        pass
    finally:
        if node is not None:
            for timer in node.timers:
                timer.cancel()
        teardown = threading.Thread(target=lambda: (node and node.destroy_node(),
                                                    rclpy.try_shutdown()), daemon=True)
        teardown.start()
        teardown.join(TEARDOWN_TIMEOUT_S)
        for signum in (signal.SIGINT, signal.SIGTERM):  # Python's exit would restore SIG_DFL
            signal.signal(signum, signal.SIG_IGN)
        if teardown.is_alive():
            print(f'cacc: the DDS teardown did not end within {TEARDOWN_TIMEOUT_S:g} s; leaving '
                  'without it', file=sys.stderr, flush=True)
            sys.stdout.flush()
            os._exit(code)
    sys.exit(code)


if __name__ == '__main__':
    main()

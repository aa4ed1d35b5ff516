"""
An external vehicle node with the paper's law, written from docs/controller_contract.md alone.

It uses rclpy and common_interfaces only, nothing of platoon_ros: the proof that the contract page
is enough (test/graph/test_external.py runs it as vehicle 3 of paper_delay and compares the run
with the built-in vehicle's). The law is eq. (ours-del) of the paper with the sign correction of
NOTES.md and the delay compensation of Section V, history ``frozen``, cooperative mode only: a
predecessor control that is missing (its watermark came, or the realtime wait is over) is held.

The ``fault`` parameter breaks the node on purpose, for ``platoon check``'s tests:
``skip_every_10th`` (no control for periods 9, 19, ...), ``own_clock`` (controls stamped with the
node's clock), ``publish_nan`` (a NaN control from period 50 on), ``never_ready`` (never says it is
ready), ``linger`` (stays after the run's end and keeps publishing controls).
"""
import math
import sys

from diagnostic_msgs.msg import KeyValue
from geometry_msgs.msg import AccelStamped, TwistStamped
import rclpy
from rclpy.duration import Duration
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile
from rclpy.qos import ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Range
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

GRAVITY_MPS2 = 9.81
RELIABLE, LOCAL = ReliabilityPolicy.RELIABLE, DurabilityPolicy.TRANSIENT_LOCAL
PERIODIC = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=200, reliability=RELIABLE,
                      durability=LOCAL)
LATCHED = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=RELIABLE,
                     durability=LOCAL)
RUN = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=RELIABLE, durability=LOCAL,
                 liveliness=LivelinessPolicy.AUTOMATIC,
                 liveliness_lease_duration=Duration(seconds=3.0))
READY = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=RELIABLE, durability=LOCAL)
FAULTS = ('', 'skip_every_10th', 'own_clock', 'publish_nan', 'never_ready', 'linger')


def stamp_ns(stamp):
    """Return the integer nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def resistance(v, gamma, drag):
    """Return f(v) = -gamma*g - drag*v*|v| (m/s^2), the contract's vehicle model."""
    return -(gamma * GRAVITY_MPS2 + drag * (v * abs(v)))


def potential_gradient(z, sigma, c):
    """Return grad_{y_k} V(||z||_sigma) for V(s) = ln(s^2) + c/s^2 (the paper, eq. apfLucian)."""
    root = math.sqrt(1.0 + z * z)
    s = (root - 1.0) / sigma
    return -(2.0 / s - 2.0 * c / (s * s * s)) * z / (sigma * root)


class PaperVehicle(Node):
    """Vehicle k: the paper's law, one control per period, as the contract says."""

    def __init__(self):
        super().__init__('vehicle')
        param = self.declare_parameter
        self.run_id = param('run_id', '').value
        self.mode = param('mode', 'lockstep').value
        period_s = param('control_period_s', 0.01).value
        theta_s = param('theta_s', 0.0).value
        self.gamma = param('gamma', 0.011).value
        self.drag = param('drag', 0.463).value
        self.beta = param('beta', 100.0).value
        self.sigma = param('sigma', 1.0).value
        self.c = param('potential_c', 100.0).value
        self.fault = param('fault', '').value
        if self.fault not in FAULTS:
            raise ValueError(f'fault: expected one of {FAULTS}, got {self.fault!r}')
        self.period_s = period_s
        self.period_ns = round(period_s * 1e9)
        self.m = round(theta_s / period_s)          # theta in periods
        self.t0_ns = None
        self.next_n = 0
        self.readings = {}       # stamp (ns) -> {'gap': .., 'rate': .., 'speed': ..}
        self.samples = {}        # period -> u_{k-1} (m/s^2)
        self.held = 0.0          # the newest predecessor control used (history: 0)
        self.watermark_ns = -1
        self.history = []        # (gap, rate, speed) of every period, for the theta-shifted values
        self.window_m = 0.0      # integral of v over (t - theta, t] (m), trapezoids
        self.steps = []          # each period's trapezoid (m)
        self.predecessor = None  # (gamma, drag)
        self.joined = False
        self.ready_sent = False
        self.done = False
        self.exit_code = 0
        self.wait_timer = None
        self.control_pub = self.create_publisher(AccelStamped, 'control', PERIODIC)
        layout = MultiArrayLayout(dim=[MultiArrayDimension(label='gamma,drag', size=2, stride=2)])
        model = Float64MultiArray(data=[float(self.gamma), float(self.drag)], layout=layout)
        self.model_pub = self.create_publisher(Float64MultiArray, 'model', LATCHED)
        self.model_pub.publish(model)
        self.ready_pub = self.create_publisher(KeyValue, '/platoon/ready', READY)
        self.create_subscription(Range, 'gap', lambda msg: self.on_reading(
            msg.header.stamp, 'gap', msg.range), PERIODIC)
        self.create_subscription(TwistStamped, 'gap_rate', lambda msg: self.on_reading(
            msg.header.stamp, 'rate', msg.twist.linear.x), PERIODIC)
        self.create_subscription(TwistStamped, 'speed', lambda msg: self.on_reading(
            msg.header.stamp, 'speed', msg.twist.linear.x), PERIODIC)
        self.create_subscription(AccelStamped, 'predecessor_control', self.on_sample, PERIODIC)
        self.create_subscription(Float64MultiArray, 'predecessor_model', self.on_model, LATCHED)
        self.create_subscription(Clock, '/plant/start_time', self.on_start, LATCHED)
        self.create_subscription(KeyValue, '/platoon/run', self.on_run, RUN,
                                 event_callbacks=SubscriptionEventCallbacks(
                                     liveliness=self.on_liveliness))
        self.join_timer = self.create_timer(20.0, self.join_timed_out)

    # --- membership -------------------------------------------------------------------------
    def on_run(self, msg):
        if msg.key == self.run_id and msg.value == 'ended':
            self.leave(0)
        elif msg.key == self.run_id:
            self.joined = True
            self.announce()
        elif not self.joined and msg.value == 'running':
            self.get_logger().error(f'run {msg.key} is not my run {self.run_id}')
            self.leave(4)

    def join_timed_out(self):
        self.destroy_timer(self.join_timer)
        if not self.joined:
            self.get_logger().error(f'run {self.run_id} was not announced within 20 s')
            self.leave(4)

    def on_liveliness(self, info):
        if info.alive_count == 0 and self.joined:
            self.leave(0)

    def leave(self, status):
        if self.fault == 'linger':
            self.create_timer(0.01, self.linger)
            return
        self.exit_code = status
        self.done = True

    def linger(self):
        """Publish a control stamped after the run (the ``linger`` fault), every 10 ms."""
        self.next_n += 1
        self.publish(self.next_n, 0.0)

    def announce(self):
        if self.joined and self.predecessor is not None and not self.ready_sent \
                and self.fault != 'never_ready':
            self.ready_sent = True
            self.ready_pub.publish(KeyValue(key=self.get_fully_qualified_name(),
                                            value=self.run_id))

    # --- inputs -----------------------------------------------------------------------------
    def on_model(self, msg):
        if len(msg.data) == 2:
            self.predecessor = (msg.data[0], msg.data[1])
            self.announce()
            self.advance()

    def on_start(self, msg):
        if self.t0_ns is None:
            self.t0_ns = stamp_ns(msg.clock)
            self.advance()

    def on_reading(self, stamp, key, value):
        self.readings.setdefault(stamp_ns(stamp), {})[key] = value
        self.advance()

    def on_sample(self, msg):
        stamp = stamp_ns(msg.header.stamp)
        if msg.header.frame_id == 'watermark':
            self.watermark_ns = max(self.watermark_ns, stamp)
        elif self.t0_ns is not None and (stamp - self.t0_ns) % self.period_ns == 0 \
                and math.isfinite(msg.accel.linear.x):
            self.samples[(stamp - self.t0_ns) // self.period_ns] = msg.accel.linear.x
        self.advance()

    # --- the law, period by period --------------------------------------------------------
    def advance(self, give_up=False):
        while self.t0_ns is not None and self.predecessor is not None and not self.done:
            n = self.next_n
            t_n = self.t0_ns + n * self.period_ns
            have = self.readings.get(t_n, {})
            if len(have) < 3:
                return
            needed = n - self.m
            if needed >= 0 and needed not in self.samples and not give_up:
                if self.mode == 'lockstep' and self.watermark_ns < t_n:
                    return  # the sample may still come: wait for it or its watermark
                if self.mode == 'realtime':
                    if self.wait_timer is None:
                        self.wait_timer = self.create_timer(0.5 * self.period_s, self.wait_over)
                    return
            if self.wait_timer is not None:
                self.destroy_timer(self.wait_timer)
                self.wait_timer = None
            give_up = False
            del self.readings[t_n]
            older = [p for p in self.samples if p <= needed]
            if older:  # the sample of period needed, else the newest before it: held
                self.held = self.samples[max(older)]
            for p in older:
                del self.samples[p]
            u = self.law(have['gap'], have['rate'], have['speed'], self.held)
            self.next_n = n + 1
            if self.fault == 'skip_every_10th' and n % 10 == 9:
                continue
            if self.fault == 'publish_nan' and n >= 50:
                u = math.nan
            self.publish(n, u)

    def wait_over(self):
        self.destroy_timer(self.wait_timer)
        self.wait_timer = None
        self.advance(give_up=True)

    def law(self, gap, rate, speed, u_prev):
        """
        Compute u_k = u_{k-1}(t - theta) + beta*z_v - grad V(z) - f_k(v_k) + f_{k-1}(v_k).

        z, z_v are the theta-shifted measurements of Section V (history frozen: the past stood
        still at t = 0).
        """
        n = len(self.history)
        self.history.append((gap, rate, speed))
        step = 0.0 if n == 0 else 0.5 * (self.history[n - 1][2] + speed) * self.period_s
        self.steps.append(step)
        if self.m == 0:
            z, z_v = gap, rate
        else:
            oldest = self.steps[n - self.m] if n >= self.m else 0.0
            self.window_m = (self.window_m - oldest) + step
            gap_d, rate_d, speed_d = self.history[max(0, n - self.m)]
            z = gap_d - self.window_m
            z_v = (rate_d - speed) + speed_d
        u_local = self.beta * z_v - potential_gradient(z, self.sigma, self.c)
        u_local = u_local + (resistance(speed, *self.predecessor)
                             - resistance(speed, self.gamma, self.drag))
        return u_prev + u_local

    def publish(self, n, u):
        msg = AccelStamped()
        if self.fault == 'own_clock':
            msg.header.stamp = self.get_clock().now().to_msg()
        else:
            t = self.t0_ns + n * self.period_ns
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
        msg.header.frame_id = self.get_name()
        msg.accel.linear.x = float(u)
        self.control_pub.publish(msg)


def main(args=None):
    """Spin until the run ends, then exit with the node's status."""
    rclpy.init(args=args)
    node = PaperVehicle()
    try:
        while rclpy.ok() and not node.done:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        code = node.exit_code
        node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


if __name__ == '__main__':
    main()

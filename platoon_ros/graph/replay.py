"""
The replay engine of ``platoon replay``: a recorded vehicle's inputs fed again to its real node.

:func:`input_topics` names what vehicle K takes in, :func:`input_feed` reads it from the bag in
publishing order with its flow control, and :class:`VehicleReplay` runs the vehicle node alone on a
ROS domain of its own, publishes the feed into it and collects the controls it computes.
"""
from collections import Counter
import os
import time

from platoon_ros.bag import ros_qos
from platoon_ros.bag.decode import decode, message_class
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.launcher import Launcher, RunError
from platoon_ros.graph.recorded import period_of
from platoon_ros.graph.ros_env import ros_environment
from platoon_ros.nodes import interfaces as ifc
import rclpy
from rclpy.executors import SingleThreadedExecutor

#: How many periods ahead of the node's next period the inputs may run while it has all it needs.
WINDOW_PERIODS = 10
#: How long the vehicle node may take to start and subscribe to every input (s, wall).
STARTUP_TIMEOUT_S = 60.0
#: How long the vehicle node may publish no control while it has the inputs of its next period (s).
STALL_TIMEOUT_S = 15.0
#: KEEP_LAST depth of the input publishers (messages); the flow control keeps far fewer
#: outstanding.
QUEUE_DEPTH = 1000
# The process-wide variables of the run's ROS environment that the in-process node needs (DDS on
# loopback), as platoon run's own node sets them.
_PROCESS_WIDE_VARIABLES = ('AMENT_PREFIX_PATH', 'RMW_IMPLEMENTATION',
                           'FASTDDS_DEFAULT_PROFILES_FILE', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                           'ROS_AUTOMATIC_DISCOVERY_RANGE')


def latched_inputs(k):
    """
    Return the latched topics vehicle ``k`` listens to.

    The start time and its predecessor's model.
    """
    return [ifc.START_TIME] + ([f'{ifc.vehicle_namespace(k - 1)}/{ifc.MODEL}'] if k > 0 else [])


def reading_inputs(k):
    """
    Vehicle ``k``'s readings, one message of each per period.

    Speed, and a follower's gap and gap rate.
    """
    ns = ifc.vehicle_namespace(k)
    return [f'{ns}/{ifc.SPEED}'] + ([f'{ns}/{ifc.GAP}', f'{ns}/{ifc.GAP_RATE}'] if k > 0 else [])


def predecessor_inputs(k):
    """Return a follower's predecessor control (through its relay); none for the leader."""
    return [f'{ifc.vehicle_namespace(k)}/{ifc.PREDECESSOR_CONTROL}'] if k > 0 else []


def input_topics(k):
    """Every topic vehicle ``k`` takes an input from, under its recorded name."""
    return latched_inputs(k) + reading_inputs(k) + predecessor_inputs(k)


def input_feed(bag, k, t0_ns, period_ns, delay_periods):
    """
    Vehicle ``k``'s input messages to publish, in recorded order.

    Up to the last period whose inputs are all in the bag. Period n uses its readings and, for a
    follower with ``n >= delay_periods``, the predecessor control stamped ``n - delay_periods`` or,
    when the link lost it (lockstep), the relay's watermark stamped n.

    :return: ``([(period that uses it, topic, bytes)], last_period, what period last_period + 1
        lacks)``; latched messages (start time, model) have period -1.
    """
    latched, predecessor = latched_inputs(k), predecessor_inputs(k)
    messages = []
    present = {topic: set() for topic in reading_inputs(k) + predecessor}
    watermarks = {topic: set() for topic in predecessor}
    for record in bag.messages(input_topics(k)):
        if record.topic in latched:
            messages.append((-1, record.topic, record.data))
            continue
        msg = decode(record)
        stamp_period = period_of(msg, t0_ns, period_ns)
        if record.topic in predecessor and msg.header.frame_id == ifc.WATERMARK_FRAME:
            # A lockstep relay's watermark: what period stamp_period decides on if a control is
            # missing.
            watermarks[record.topic].add(stamp_period)
            messages.append((stamp_period, record.topic, record.data))
            continue
        present[record.topic].add(stamp_period)
        used_in = stamp_period + delay_periods if record.topic in predecessor else stamp_period
        messages.append((used_in, record.topic, record.data))
    n = 0
    while True:
        lacking = {t: n for t in reading_inputs(k) if n not in present[t]}
        lacking.update({
            t: n - delay_periods
            for t in predecessor if n >= delay_periods and n -
            delay_periods not in present[t] and n not in watermarks[t]
        })
        if lacking:
            break
        n += 1
    missing = 'the bag has no ' + ', '.join(f'{t} of period {p}' for t, p in lacking.items())
    return [m for m in messages if m[0] < n], n - 1, missing


class VehicleReplay:
    """
    The vehicle node under replay (a child process) and the node that feeds it, on one ROS domain.

    The vehicle node runs as ``python -m platoon_ros.nodes.vehicle`` with the parameters of the
    run's node plan (platoon_ros.graph.plan.node_plan), in lockstep mode. This process republishes,
    on the recorded topic names, with the recorded QoS and as the recorded bytes, in recorded
    order: /plant/start_time, the predecessor's latched model (/vehicle_<K-1>/model) and vehicle
    K's gap, gap_rate, speed and predecessor_control. Flow control: once every input of the node's
    next period has been sent, it sends nothing used more than :data:`WINDOW_PERIODS` periods later
    until the node has published that period's control, and it gives up when the node publishes
    nothing for :data:`STALL_TIMEOUT_S` although it has all it needs. (The recorded order across
    topics is the recorder's processing order: a backlog of one topic can come tens of periods
    after another's, so the window counts only once the node can make progress, and never
    deadlocks.) Each control the node publishes on /vehicle_<K>/control is matched by stamp with
    the recorded one; fewer controls compared than the vehicle computed in the run (every period
    it drove in the lane, of the plant's final ``periods`` on /diagnostics or, without it, of the
    scenario's duration) fail the replay.

    A context manager: on exit the feeding node is destroyed and the child stopped (SIGINT, then
    SIGKILL), also on Ctrl-C and on failure. :attr:`controls` maps each control's stamp (ns) to
    ``accel.linear.x`` (m/s^2) as the node published it.
    """

    def __init__(self, spec, topics, domain_id, run_dir, t0_ns, period_ns):
        """
        Create the vehicle replay.

        :param spec: the vehicle's NodeSpec (parameters already overridden).
        :param topics: the input topics' TopicInfo from the bag, by name (types and offered QoS).
        :param domain_id: ROS domain of the replay.
        :param run_dir: directory for the node's parameter file and log.
        :param t0_ns: start time of the recorded run (ns); ``period_ns`` its control period (ns).
        """
        self.spec = spec
        self.topics = topics
        self.domain_id = domain_id
        self.t0_ns, self.period_ns = t0_ns, period_ns
        self.controls = {}
        self.next_period = 0
        self.env = ros_environment(domain_id)
        self.launcher = Launcher([spec], self.env, run_dir)
        self.log_name = spec.fqn.strip('/').replace('/', '.')
        self._context = None

    def __enter__(self):
        os.environ.update({k: self.env[k] for k in _PROCESS_WIDE_VARIABLES})
        self.launcher.start()
        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=self.domain_id,
                   signal_handler_options=rclpy.SignalHandlerOptions.NO)
        self.node = rclpy.create_node('platoon_replay', context=self._context)
        self.publishers = {
            name: self.node.create_publisher(
                message_class(info.type), name,
                ros_qos.playback_qos(info.offered_qos_profiles, QUEUE_DEPTH))
            for name, info in self.topics.items()
        }
        control = f'{self.spec.namespace}/{ifc.CONTROL}'
        self.subscription = self.node.create_subscription(
            ifc.MESSAGE_TYPES[ifc.CONTROL], control, self._on_control, ifc.PERIODIC_QOS)
        self.executor = SingleThreadedExecutor(context=self._context)
        self.executor.add_node(self.node)
        return self

    def __exit__(self, *exc):
        if self._context is not None:
            self.executor.shutdown()
            self.node.destroy_node()
            self._context.try_shutdown()
        self.launcher.stop()
        return False

    def _on_control(self, msg):
        stamp = ifc.stamp_ns(msg.header.stamp)
        self.controls[stamp] = msg.accel.linear.x
        self.next_period = max(self.next_period, (stamp - self.t0_ns) // self.period_ns + 1)

    def run(self, feed, last_period):
        """
        Publish ``feed`` with flow control, then wait for the control of ``last_period``.

        Publish ``feed`` (``(period that uses it, topic, bytes)``, in order) with the flow control
        of the module docstring, then wait until the node has published the control of
        ``last_period``; returns None, or why it stopped early (it stalled).
        """
        self._wait_connected()
        inputs = Counter(n for n, _, _ in feed)
        sent = Counter()
        for n, topic, data in feed:
            while self.next_period < n - WINDOW_PERIODS and sent[self.next_period] == inputs[
                    self.next_period]:
                stalled = self._wait_for_period(self.next_period + 1)
                if stalled:
                    return stalled
            self.publishers[topic].publish(data)
            sent[n] += 1
        return self._wait_for_period(last_period + 1)

    def _wait_connected(self):
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while not (all(p.get_subscription_count() for p in self.publishers.values())
                   and self.subscription.get_publisher_count()):
            self._check_node()
            if time.monotonic() > deadline:
                unmatched = [
                    t for t, p in self.publishers.items() if not p.get_subscription_count()
                ]
                raise GraphError(
                    f'the vehicle node did not subscribe to {unmatched or "nothing"} or publish '
                    f'control within {STARTUP_TIMEOUT_S:g} s; its log:\n'
                    f'{self.launcher.log_tail(self.log_name)}')
            self.executor.spin_once(timeout_sec=0.05)

    def _wait_for_period(self, period):
        """
        Spin until the node has published every control before ``period``.

        A message if it stalls.
        """
        last_progress, progress = time.monotonic(), self.next_period
        while self.next_period < period:
            self._check_node()
            if self.next_period != progress:
                last_progress, progress = time.monotonic(), self.next_period
            elif time.monotonic() - last_progress > STALL_TIMEOUT_S:
                return (
                    f'the vehicle node published no control for period {self.next_period} within '
                    f'{STALL_TIMEOUT_S:g} s (waiting for period {period - 1}); its log:\n'
                    f'{self.launcher.log_tail(self.log_name, lines=5)}')
            self.executor.spin_once(timeout_sec=0.05)
        return None

    def _check_node(self):
        try:
            self.launcher.check_alive()
        except RunError as err:
            raise GraphError(f'replay: {err}') from None

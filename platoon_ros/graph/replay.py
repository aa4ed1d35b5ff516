"""
``platoon replay BAG --vehicle K``: run a recorded vehicle's controller again and check it.

Starts the real vehicle node of vehicle K (0 = the leader) with the parameters the recorded run
gave it, rebuilt from the scenario recorded in the bag (``--param NAME=VALUE`` changes one, e.g. to
try another gain), feeds it the inputs it received in the run (its readings, its predecessor's
controls, the start time, its predecessor's model) as they were recorded, and compares each control
it computes with the recorded one. The replay runs on a ROS domain of its own, without the plant or
the other vehicles; it takes a few seconds.

Exit status: 0 if every control is within ``--tolerance`` of the recorded one; 1 if one differs by
more, or if the bag lacks periods the vehicle computed in the run (a truncated bag is replayed as
far as it goes, and fails); 2 for bad input (no bag, a bag without the topics needed, a bad vehicle
index or parameter).

A lockstep recording replays exactly. A realtime recording replays exactly where the vehicle had
its predecessor's control in time; where it held the last one, the replay differs.
"""
from collections import Counter
import os
import signal
import sys
import tempfile
import time

from platoon_ros.bag import ros_qos
from platoon_ros.bag.decode import decode, message_class
from platoon_ros.cli.common import add_subcommand, CliError
from platoon_ros.graph.launcher import Launcher, RunError
from platoon_ros.graph.plan import node_plan
from platoon_ros.graph.recorded import (decoded, open_bag, period_of, recorded_mode,
                                      recorded_scenario, require_topics, run_periods,
                                      start_time_ns)
from platoon_ros.graph.ros_env import allocate_domain_id, ros_environment
from platoon_ros.core.lane import periods_in_lane
from platoon_ros.nodes import interfaces as ifc
import rclpy
from rclpy.executors import SingleThreadedExecutor
import yaml

#: Default largest accepted |replayed - recorded| control (m/s^2).
DEFAULT_TOLERANCE_MPS2 = 1e-9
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


def add_parser(subparsers):
    """Add the ``replay`` subcommand to a ``platoon`` argparse subparsers object."""
    p = add_subcommand(subparsers, 'replay',
                       "replay a vehicle's recorded inputs into the real node, compare its "
                       'controls', __doc__)
    p.add_argument('bag', help='bag of a recorded run (platoon run --record)')
    p.add_argument('--vehicle', type=int, required=True, metavar='K',
                   help='vehicle index, 0 = leader')
    p.add_argument(
        '--tolerance', type=float, default=DEFAULT_TOLERANCE_MPS2, metavar='U',
        help=f'largest accepted control difference (m/s^2, default {DEFAULT_TOLERANCE_MPS2:g})')
    p.add_argument('--param', action='append', default=[], metavar='NAME=VALUE',
                   help='override a parameter of the vehicle node (repeatable), e.g. beta=120')
    p.set_defaults(run=run)
    return p


def parse_params(entries, parameters):
    """
    ``['beta=120']`` -> ``{'beta': 120.0}``.

    Each VALUE read as YAML, an integer given for a parameter the plan holds as a float made a
    float (ROS parameters are typed).

    :param parameters: the node's planned parameters.
    :raises CliError: for an entry that is not NAME=VALUE, or whose NAME is not one of the planned
        parameters (a typo would otherwise replay the recorded controller and pass).
    """
    overrides = {}
    for entry in entries:
        name, sep, text = entry.partition('=')
        if not sep or not name or not text:
            raise CliError(f'--param {entry!r}: expected NAME=VALUE, e.g. beta=120')
        if name not in parameters:
            raise CliError(
                f'--param {entry!r}: the vehicle has no parameter {name!r}; expected one of '
                f'{", ".join(sorted(parameters))}')
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise CliError(
                f'--param {entry!r}: VALUE is not a YAML scalar or list ({exc})') from None
        if isinstance(parameters.get(name), float) and isinstance(
                value, int) and not isinstance(value, bool):
            value = float(value)
        overrides[name] = value
    return overrides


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


def _interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def run(args):
    """
    Publish ``feed`` with flow control, then wait for the control of ``last_period``.

    Replay; return 0 if every control is within the tolerance, 1 if not.
    """
    if not args.tolerance >= 0.0:
        raise CliError(f'--tolerance must be >= 0 m/s^2, got {args.tolerance}')
    bag = open_bag(args.bag)
    for recovery in bag.recoveries:
        print(f'platoon replay: warning: {recovery}; replaying what was recovered',
              file=sys.stderr)
    scenario = recorded_scenario(bag)
    k = args.vehicle
    if not 0 <= k < scenario.n_vehicles:
        raise CliError(
            f'--vehicle {k}: the recorded run {scenario.name} has vehicles '
            f'0..{scenario.n_vehicles - 1}'
        )
    control_topic = f'{ifc.vehicle_namespace(k)}/{ifc.CONTROL}'
    inputs = input_topics(k)
    require_topics(bag, [ifc.SCENARIO, control_topic] + inputs, f'replaying vehicle {k}')
    t0_ns = start_time_ns(bag)
    period_ns = ifc.seconds_to_ns(scenario.control_period_s)
    spec = next(s for s in node_plan(scenario, 'lockstep')
                if s.executable == 'vehicle' and s.namespace == ifc.vehicle_namespace(k))
    overrides = parse_params(args.param, spec.parameters)
    spec.parameters.update(overrides)

    recorded = {ifc.stamp_ns(msg.header.stamp): msg.accel.linear.x
                for _, msg in decoded(bag, [control_topic])[control_topic]}
    periods = run_periods(bag, scenario)
    due = periods_in_lane(scenario.n_vehicles, scenario.outside, scenario.events, periods)[k]
    feed, last_period, missing = _feed(bag, k, t0_ns, period_ns, scenario.delay_periods)
    expected = sorted(s for s in recorded if (s - t0_ns) // period_ns <= last_period)
    if not expected:
        raise CliError(
            f'{bag.path}: no period of vehicle {k} has both its control and its inputs recorded '
            f'({missing})')
    skipped = len(recorded) - len(expected)
    if skipped:
        print(
            f'platoon replay: warning: {skipped} recorded controls after period {last_period} not '
            'compared: '
            f'{missing}', file=sys.stderr)
    print(
        f'replaying vehicle {k} of {scenario.name} from {bag.path}: {len(feed)} input messages, '
        f'{len(expected)} controls to compare' +
        (f', overriding {overrides}' if overrides else ''), flush=True)
    signal.signal(signal.SIGTERM, _interrupt)  # SIGTERM stops the vehicle node as Ctrl-C does
    with allocate_domain_id() as lease, tempfile.TemporaryDirectory(
            prefix='platoon_replay_') as run_dir:
        topics = {topic: bag.topics[topic] for topic in inputs}
        with VehicleReplay(spec, topics, lease.domain_id, run_dir, t0_ns, period_ns) as replay:
            stalled = replay.run(feed, (expected[-1] - t0_ns) // period_ns)
    return _compare(recorded, replay.controls, expected, t0_ns, period_ns, args.tolerance, stalled,
                    (due, f'vehicle {k} computed in the run ({periods} periods); {missing}'),
                    recorded_mode(bag))


def _feed(bag, k, t0_ns, period_ns, delay_periods):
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
                raise CliError(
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
            raise CliError(f'replay: {err}') from None


def _compare(recorded, replayed, expected, t0_ns, period_ns, tolerance, stalled, due, mode):
    """
    Print the largest difference and return the exit status.

    0 if every control of the run was compared and within ``tolerance``, else 1. Stamps are
    printed in run time (s from period 0, ``t0_ns``).

    :param due: ``(count, what)``: how many controls the vehicle computed in the run, and a phrase
        saying whose and what the bag lacks.
    :param mode: the recorded run's mode (platoon_ros.graph.recorded.recorded_mode): a realtime
        run's differences get their likely reason.
    """
    missing = [s for s in expected if s not in replayed]
    compared = [s for s in expected if s in replayed]
    incomplete = len(compared) < due[0]
    if stalled:
        print(f'platoon replay: {stalled}', file=sys.stderr)
    largest = 0.0
    if compared:
        worst = max(compared, key=lambda s: abs(replayed[s] - recorded[s]))
        largest = abs(replayed[worst] - recorded[worst])
        n = (worst - t0_ns) // period_ns
        print(
            f'{len(compared)} controls compared: largest |replayed - recorded| = {largest:.3g} '
            'm/s^2 at '
            f't = {(worst - t0_ns) * 1e-9:.3f} s (period {n}): recorded {recorded[worst]!r}, '
            'replayed '
            f'{replayed[worst]!r}'
        )
    if missing:
        print(
            f'{len(missing)} recorded controls were not replayed (the first at t = '
            f'{(missing[0] - t0_ns) * 1e-9:.3f} s)'
        )
    if incomplete:
        print(f'the bag is incomplete: {len(compared)} of the {due[0]} controls {due[1]}')
    ok = bool(compared) and not missing and not incomplete and largest <= tolerance
    print(f'{"PASS" if ok else "FAIL"}: tolerance {tolerance:g} m/s^2')
    if not ok and mode == 'realtime' and largest > tolerance:
        print("(a realtime recording: where the vehicle held its predecessor's last control, "
              'drove autonomously or read a reading late, the replay, which gives it every input '
              "on time, differs; the run's health line says where it degraded. A lockstep "
              'recording replays exactly.)')
    return 0 if ok else 1

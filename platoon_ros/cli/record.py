"""
``platoon record``: record the ROS graph into a bag (rosbag2 Jazzy layout, MCAP) until Ctrl-C.

Records on the domain of ROS_DOMAIN_ID (``platoon run`` prints the domain it leased). Without
``--topics`` or ``--regex`` it records every platoon topic (``/vehicle_<k>/...``, ``/plant/...``,
``/platoon/...``), /clock and /diagnostics. Log times are receive times; ``--use-sim-time`` makes
them the time of the last /clock message received, as rosbag2's ``--use-sim-time`` does. On a
terminal it shows how many messages it has recorded on stderr (``--quiet``: none). Ctrl-C or
SIGTERM finishes the bag (MCAP summaries, ``metadata.yaml``); a SIGKILL loses at most the last
half second.

``platoon run --record DIR`` records a run from its first period to its end instead, and checks
the bag against the run.
"""
from platoon_ros.bag.errors import BagError
from platoon_ros.bag.reader import BagReader
from platoon_ros.bag.writer import COMPRESSIONS
from platoon_ros.cli.common import add_subcommand, CliError
from platoon_ros.cli.outputs import check_output, NEW_DIRECTORY
from platoon_ros.cli.progress import add_quiet_option, echo, progress, REDRAW_S
from platoon_ros.cli.recorded import recorded_scenario, start_time_ns
from platoon_ros.cli.ros_env import command_rcl_arguments
from platoon_ros.core.scenario import ScenarioError
from platoon_ros.nodes import _cdr
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.recorder import Recorder
from platoon_ros.nodes.spin import spin
import rclpy
from rclpy.parameter import Parameter


def add_parser(subparsers):
    """Add the ``record`` subcommand to a ``platoon`` argparse subparsers object."""
    p = add_subcommand(subparsers, 'record', 'record the ROS graph into a bag until Ctrl-C',
                       __doc__)
    p.add_argument('--output', '-o', metavar='DIR',
                   help='bag directory to create (default rosbag2_<date-time>)')
    p.add_argument('--topics', nargs='+', metavar='TOPIC', default=[],
                   help='record these topics (fully qualified names)')
    p.add_argument('--regex', metavar='R', default='',
                   help='record the topics whose full name matches R (".*": every visible topic)')
    p.add_argument('--exclude', metavar='R', default='', help='never record topics matching R')
    p.add_argument('--compression', choices=sorted(COMPRESSIONS), default='zstd',
                   help='MCAP chunk compression (default zstd)')
    p.add_argument('--split-size', type=int, default=0, metavar='BYTES',
                   help='start a new .mcap file once one holds BYTES (default 0: never)')
    p.add_argument('--split-duration', type=float, default=0.0, metavar='S',
                   help='start a new .mcap file once one spans S seconds (default 0: never)')
    p.add_argument('--use-sim-time', action='store_true',
                   help='log times from /clock (sim time) instead of the receive times')
    add_quiet_option(p)
    p.set_defaults(run=run)
    return p


def recorder_overrides(args):
    """Return the recorder node's parameters for the command line ``args``."""
    overrides = [
        Parameter('topic_regex', value=args.regex),
        Parameter('exclude_regex', value=args.exclude),
        Parameter('compression', value=args.compression),
        Parameter('split_size_bytes', value=args.split_size),
        Parameter('split_duration_s', value=float(args.split_duration)),
    ]
    if args.use_sim_time:
        overrides.append(Parameter('use_sim_time', value=True))
    if args.output:
        overrides.append(Parameter('output_dir', value=args.output))
    if args.topics:
        overrides.append(Parameter('topics', value=list(args.topics)))
    return overrides


def run(args):
    """Record until Ctrl-C or SIGTERM; return 0 once the bag is finished."""
    if args.output:
        check_output('--output', args.output, NEW_DIRECTORY)
    rclpy.init(args=command_rcl_arguments())
    try:
        node = Recorder(parameter_overrides=recorder_overrides(args))
    except (ValueError, BagError) as exc:
        rclpy.try_shutdown()
        raise CliError(f'record: {exc}') from None
    bar = progress(args, unit='messages', desc='recorded')
    echo(bar, f'recording into {node.config.output_dir} (Ctrl-C to stop)')
    if not bar.disable:
        node.create_timer(REDRAW_S, lambda: bar.update(node.message_count - bar.n))
    try:
        spin(node)
    finally:
        bar.close()
        node.destroy_node()
        rclpy.try_shutdown()  # destroy_node finished the bag and said so
    return 0


def missing_messages(bag: BagReader, vehicles: int, periods: int, lockstep: bool,
                     in_lane: list[int] | None = None,
                     relay_lag_periods: int | None = None) -> list[str]:
    """
    Return what the bag of a recorded run lacks, one line per topic; empty if it has it all.

    A run of ``periods`` control periods publishes ``periods + 1`` ground-truth messages (the last
    one is the state at the end), one reading of each kind per period and vehicle in the lane, one
    latched model per vehicle, its start time and its scenario; in lockstep /clock ticks once a
    period (``periods + 1`` ticks) and every vehicle in the lane publishes one control per period
    (in realtime the last ones may not be computed). Each line says how many messages of the topic
    are in the bag against how many the run published and, for a per-period topic, which periods
    the bag holds (:func:`recorded_periods`).

    :param bag: the bag, read back after the recorder finished it.
    :param vehicles: vehicles of the run, leader included.
    :param periods: control periods the plant integrated.
    :param lockstep: whether the run was in lockstep mode.
    :param in_lane: with lane events, per vehicle the number of those periods it drove in the lane
        (platoon_ros.core.lane); None: every vehicle, every period.
    :param relay_lag_periods: m if every relay publishes each control once, within m periods, and
        no watermark (:func:`relay_lag_periods`); then each follower's ``predecessor_control``
        holds at least the controls stamped before period ``periods - m``, which the relay released
        at a tick before the plant's last period. None: the relays' outputs are not checked.
    """
    expected = {ifc.GROUND_TRUTH: periods + 1, ifc.START_TIME: 1, ifc.SCENARIO: 1}
    per_period = {ifc.GROUND_TRUTH, ifc.CLOCK}
    if lockstep:
        expected[ifc.CLOCK] = periods + 1  # the plant's tick of every period, the last one's too
    for k in range(vehicles):
        ns = ifc.vehicle_namespace(k)
        driven = periods if in_lane is None else in_lane[k]
        expected[f'{ns}/{ifc.SPEED}'] = driven
        expected[f'{ns}/{ifc.MODEL}'] = 1
        if k > 0:
            expected[f'{ns}/{ifc.GAP}'] = driven
            expected[f'{ns}/{ifc.GAP_RATE}'] = driven
        if lockstep:
            expected[f'{ns}/{ifc.CONTROL}'] = driven
        if relay_lag_periods is not None and k > 0:
            expected[f'{ns}/{ifc.PREDECESSOR_CONTROL}'] = max(0, periods - relay_lag_periods)
        per_period.update(f'{ns}/{topic}' for topic in (ifc.SPEED, ifc.GAP, ifc.GAP_RATE,
                                                        ifc.CONTROL, ifc.PREDECESSOR_CONTROL))
    problems = []
    for topic, count in expected.items():
        recorded = bag.topics[topic].message_count if topic in bag.topics else 0
        if recorded < count:
            problem = f'{topic}: {recorded} messages recorded, the run published {count}'
            if topic in per_period and recorded:
                problem += f'; periods in the bag: {recorded_periods(bag, topic)}'
            problems.append(problem)
    return problems


def relay_lag_periods(scenario, lockstep: bool) -> int | None:
    """
    Return theta in periods if every relay of a run of ``scenario`` publishes each control once.

    At most theta after its stamp, and no watermark: lockstep, the paper's law, no lane events,
    links that lose nothing, duplicate nothing and deliver within theta
    (core.delay.LinkConfig.always_within), so that a watermark is never due
    (core.link.LockstepLink). None otherwise.
    """
    if (lockstep and scenario.controller.law == 'paper' and not scenario.has_lane_events
            and scenario.links.always_within(scenario.theta_s)
            and scenario.links.duplicate_probability == 0.0):
        return scenario.delay_periods
    return None


def recorded_periods(bag: BagReader, topic: str) -> str:
    """
    Return the periods of a per-period topic's messages in the bag.

    As ranges (``0-1233, 1236-9999``), from their stamps, the run's start time (/plant/start_time)
    and control period (the scenario on /platoon/scenario); ``unknown`` if the bag lacks either.
    """
    try:
        t0_ns, period_ns = start_time_ns(bag), ifc.seconds_to_ns(
            recorded_scenario(bag).control_period_s)
    except (CliError, ScenarioError):
        return 'unknown'
    found = sorted({(_cdr.stamp_ns(m.data) - t0_ns) // period_ns for m in bag.messages([topic])})
    ranges, start = [], found[0]
    for before, after in zip(found, found[1:] + [None]):
        if after != before + 1:
            ranges.append(f'{start}' if start == before else f'{start}-{before}')
            start = after
    return ', '.join(ranges)

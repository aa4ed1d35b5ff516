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
from platoon_ros.bag.writer import COMPRESSIONS
from platoon_ros.cli.common import add_subcommand, CliError
from platoon_ros.cli.outputs import check_output, NEW_DIRECTORY
from platoon_ros.cli.progress import add_quiet_option, echo, progress, REDRAW_S
from platoon_ros.graph.ros_env import command_rcl_arguments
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

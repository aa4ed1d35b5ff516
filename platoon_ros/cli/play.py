"""
``platoon play BAG``: republish a recorded bag with its timing, optionally with /clock.

Each topic is published with its recorded type and the QoS its publishers offered; the
recorded relative timing is kept, scaled by ``--rate``. ``--clock [HZ]`` also publishes
/clock (default 100 Hz) so that nodes with ``use_sim_time`` follow the replay; put it after
BAG. A truncated bag (a recorder that was killed) is played up to its last complete chunk.
``--start-offset S`` plays from S seconds into the bag with the bag's timing from there; the
progress counts the messages it plays. A rate the machine cannot keep is said on stderr as soon as
a message is half a second late (the last line gives the lateness of the whole play).
"""
import sys

from platoon_ros.bag.errors import BagError
from platoon_ros.bag.player import BEHIND_S, close_player_node, Player, player_node
from platoon_ros.bag.reader import BagReader
from platoon_ros.cli.common import add_subcommand, CliError
from platoon_ros.cli.progress import add_quiet_option, progress
from platoon_ros.graph.ros_env import command_rcl_arguments

DEFAULT_CLOCK_HZ = 100.0


def add_parser(subparsers):
    """Add the ``play`` subcommand to a ``platoon`` argparse subparsers object."""
    p = add_subcommand(subparsers, 'play', 'replay a recorded bag onto the ROS graph', __doc__)
    p.add_argument('bag', help='bag directory (metadata.yaml + .mcap files) or one .mcap file')
    p.add_argument('--rate', type=float, default=1.0, metavar='R',
                   help='playback speed factor (default 1)')
    p.add_argument('--clock', type=float, nargs='?', const=DEFAULT_CLOCK_HZ, default=0.0,
                   metavar='HZ', help=f'publish /clock at HZ (default {DEFAULT_CLOCK_HZ:g} Hz)')
    p.add_argument('--topics', nargs='+', metavar='TOPIC', help='play only these topics')
    p.add_argument('--loop', action='store_true', help='start again at the end, until Ctrl-C')
    p.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                   help='skip the first S seconds of the bag')
    p.add_argument('--remap', action='append', default=[], metavar='FROM:=TO',
                   help='publish recorded topic FROM on TO (repeatable)')
    p.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='S',
                   help='before playing, wait up to S seconds for every topic to have a '
                        'subscriber')
    add_quiet_option(p)
    p.set_defaults(run=run)
    return p


def parse_remaps(remaps: list[str]) -> dict[str, str]:
    """
    ``['/a:=/b']`` -> ``{'/a': '/b'}``.

    :raises CliError: for an entry that is not ``FROM:=TO`` with two topic names.
    """
    mapping = {}
    for remap in remaps:
        source, sep, target = remap.partition(':=')
        if not sep or not source or not target:
            raise CliError(f'--remap {remap!r}: expected FROM:=TO, e.g. /gap:=/replay/gap')
        mapping[source] = target
    return mapping


def _step(bar):
    """One message further; with ``--loop``, the bar starts again after each pass."""
    if bar.n >= bar.total:
        bar.reset()
    bar.update()


def run(args) -> int:
    """Play the bag; return 0 when it was played to the end."""
    remap = parse_remaps(args.remap)
    if args.wait_for_subscribers < 0:
        raise CliError(f'--wait-for-subscribers must be >= 0 s, got {args.wait_for_subscribers}')
    try:
        bag = BagReader(args.bag)
    except BagError as exc:
        raise CliError(str(exc)) from exc
    for recovery in bag.recoveries:
        print(f'platoon play: warning: {recovery}', file=sys.stderr)
    node = player_node(rcl_args=command_rcl_arguments())
    player = None
    bar = progress(args, unit='messages', desc=f'playing {bag.path.name}')

    def behind(lateness_s, bag_time_s):
        bar.clear()
        print(f'platoon play: warning: {lateness_s:.2f} s behind the bag at {bag_time_s:.1f} s '
              f'of it (more than {BEHIND_S:g} s): this machine does not keep --rate '
              f'{args.rate:g}; the messages go out as fast as it can', file=sys.stderr,
              flush=True)
    try:
        try:
            player = Player(node, bag, rate=args.rate, clock_hz=args.clock, topics=args.topics,
                            loop=args.loop, start_offset_s=args.start_offset, remap=remap,
                            on_published=None if bar.disable else lambda: _step(bar),
                            on_behind=behind)
        except BagError as exc:
            raise CliError(str(exc)) from exc
        bar.reset(total=player.message_count)
        if args.wait_for_subscribers and not player.wait_for_subscribers(
                args.wait_for_subscribers):
            print(f'platoon play: warning: not every topic had a subscriber after '
                  f'{args.wait_for_subscribers:g} s; playing anyway', file=sys.stderr)
        stats = player.play()
        bar.close()
        print(f'played {stats.published} messages on {len(stats.per_topic)} topics '
              f'({stats.loops} pass(es), {stats.clock_ticks} /clock ticks); lateness mean '
              f'{stats.mean_lateness_s * 1e3:.3f} ms, max {stats.max_lateness_s * 1e3:.3f} ms')
    finally:
        bar.close()
        if player is not None:
            player.close()
        close_player_node(node)
    return 0

"""
``platoon run SCENARIO``: the scenario through the full ROS graph, one OS process per node.

Starts the graph over real DDS on loopback on a ROS domain of its own, waits until it is connected,
waits for the plant to end the run, stops every process (also on Ctrl-C and on failure) and prints
the summary of ``platoon sim``, computed the same way from the plant's ground truth: a lockstep run
gives the numbers of ``platoon sim``. On a terminal it shows its progress on stderr (``--quiet``:
none).

The run's files (parameter files, node logs, the plant's record ``ground_truth``) go into a
temporary run directory, removed at the end; ``--run-dir DIR`` puts them into DIR and keeps them,
``--keep`` keeps the temporary one. A run that fails keeps its run directory and says where it is.
``--record DIR`` records the run into a new bag DIR, from period 0 to its end (in lockstep with sim
time as log time).

Each run has a run id, given to every node: a node of another run refuses to take part, and every
node leaves within 2 s of the run's end. The run's domain is one without nodes of other runs (it
moves to another leased domain, or stops under ROS_DOMAIN_ID), and a node it did not start that
publishes platoon topics while it runs stops it (exit status 4), except the topics whose nodes
refuse publishers outside the run's plan (the plant's controls, the followers' links): their
messages are refused, and the summary's ``refused messages`` line counts them per node. A realtime
run ends its summary with one ``health:`` line. To restart a killed node of a realtime run:
``platoon rejoin RUN_DIR NODE``.

Exit status: the table below (the same for ``platoon check`` and the ``platoon`` fixture); 5 for a
realtime run that is INVALID: its clock slipped (ticks or readings later than half a period of
simulated time in more than 1 % of the periods), so it measured the machine, not the controller.
The DDS teardown is bounded: the summary (and ``--json``) comes out even when it deadlocks, and
``platoon run`` ends in bounded time after its run's end, whatever DDS does
(docs/controller_contract.md, "Shutting down", states the bound).

Pace (realtime): every timing of the run runs at ``--pace R`` simulated seconds per wall second
(docs/architecture.md, "Time"). ``--pace auto`` (the default) measures the pace this machine holds
for this plan before the run (a short lockstep calibration, then short realtime warm-ups that
check that pace, lower if it slipped), prints each step and runs at the pace that held; an
explicit pace is refused above the lockstep's pace, and else checked by the warm-ups and refused,
with the pace that held, if it did not hold itself, unless ``--force-pace``.

Processes: one per node (``--per-node``), or the plan in containers (``--containers N``, each a
process holding several nodes; ``--composed`` is one). By default a large plan (see --per-node)
runs in one container per core, a smaller one a process per node. Discovery: simple discovery
connects at most 32 participants on one host, so a run with more (or ``--discovery server``) starts
a Fast DDS discovery server of its own, and stops it with the run; the start line says which. The
run prints its start-up (launch to period 0), the real-time factor from period 0 to the end and the
resident memory of its processes.
"""
import argparse
import signal
import sys

from platoon_ros.bag.reader import BagReader
from platoon_ros.cli.common import (add_subcommand, CliError, format_health, format_summary,
                                    write_json)
from platoon_ros.cli.outputs import check_outputs, DIRECTORY, FILE, NEW_DIRECTORY
from platoon_ros.cli.progress import add_quiet_option, echo, progress
from platoon_ros.core.timing import MODES, Timing
from platoon_ros.graph import GraphError, run as run_through_graph
from platoon_ros.graph.exit_status import ExitStatus, help_epilog
from platoon_ros.graph.external import External, EXTERNAL_TIMEOUT_S
from platoon_ros.graph.layout import PER_NODE_LIMIT
from platoon_ros.graph.live_view import FOXGLOVE_PORT
from platoon_ros.graph.pace import pace_value
from platoon_ros.graph.run_dir import run_directory
from platoon_ros.graph.scenarios import load, scenario_yaml

#: The progress bar of a run: periods, time left, real-time factor.
RUN_BAR = ('{desc} {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt}{unit} [{elapsed}<{remaining}'
           '{postfix}]')


def add_parser(subparsers):
    p = add_subcommand(subparsers, 'run',
                       'run a scenario through the ROS graph (one process per node)', __doc__)
    p.add_argument('scenario', help='scenario name (config/scenarios) or YAML file')
    p.add_argument('--duration', type=float, metavar='S', help='override the duration (s)')
    p.add_argument(
        '--mode', choices=MODES, default=Timing.mode,
        help='lockstep: the plant owns /clock and waits for every control (deterministic, '
             'default); '
        'realtime: wall clock and timers')
    processes = p.add_mutually_exclusive_group()
    processes.add_argument(
        '--composed',
        action='store_const',
        dest='containers',
        const=1,
        help='run every node in one process (--containers 1)',
    )
    processes.add_argument(
        '--containers',
        type=_positive,
        metavar='N',
        help='run the nodes in N processes, each an executor holding several nodes',
    )
    processes.add_argument(
        '--per-node',
        action='store_const',
        dest='containers',
        const=0,
        help=f'one process per node (the default up to {PER_NODE_LIMIT} nodes; '
        'above, one container per core)',
    )
    p.add_argument(
        '--discovery',
        choices=('auto', 'simple', 'server'),
        default='auto',
        help='simple: Fast DDS simple discovery on loopback (at most 32 processes); server: a '
        "discovery server of the run's own; auto (default): the server when the run has more "
        'than 28 processes',
    )
    p.add_argument('--json', metavar='FILE', help='write the summary as JSON')
    p.add_argument('--plots', metavar='DIR', help='write PNG plots like the paper figures')
    p.add_argument('--run-dir', metavar='DIR',
                   help='put the parameter files, node logs and the ground truth into DIR and '
                        'keep them (default: a temporary directory, removed at the end)')
    p.add_argument('--keep', action='store_true',
                   help='keep the temporary run directory (a failed run keeps it anyway)')
    p.add_argument(
        '--record', metavar='DIR',
        help='record the run into the new bag directory DIR (every platoon topic, /clock, '
             '/diagnostics)')
    p.add_argument(
        '--timeout', type=float, metavar='S',
        help='give up if the run has not ended after this long (s, wall); default from the '
             'duration'
    )
    p.add_argument(
        '--strict', action='store_true',
        help='exit 1 if a vehicle collided, or if a realtime run degraded (a period held, '
             'autonomous or braked by the watchdog, a link message late, a control that missed '
             'its period)')
    p.add_argument('--foxglove', type=int, nargs='?', const=FOXGLOVE_PORT, metavar='PORT',
                   help='serve the live graph to Foxglove (WebSocket on 127.0.0.1, port PORT, '
                        f'default {FOXGLOVE_PORT}; in Foxglove: Open connection, Foxglove '
                        'WebSocket)')
    p.add_argument('--external', type=External.parse, metavar='K[,K...]',
                   help='leave the vehicle nodes of these followers to nodes you start '
                        '(docs/controller_contract.md); prints what they must do')
    p.add_argument('--external-timeout', type=float, default=EXTERNAL_TIMEOUT_S, metavar='S',
                   help='how long to wait for the external nodes to be ready (s, wall; default '
                        '%(default)g)')
    p.add_argument('--pace', type=_pace, default='auto', metavar='R',
                   help='realtime: simulated seconds per wall second, 0 < R <= 1, or auto '
                        '(default): the pace a short calibration of this plan (lockstep, then '
                        'realtime warm-ups) says this machine holds; a run that slipped is '
                        'INVALID (exit 5)')
    p.add_argument('--force-pace', action='store_true',
                   help='run at --pace R even where the calibration would refuse it (and skip it)')
    add_quiet_option(p)
    p.epilog = help_epilog('run')
    p.set_defaults(run=run)
    return p


def _positive(text):
    """Return an argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f'expected an integer >= 1, got {text!r}')
    return value


def _pace(text):
    """Return an argparse type: ``auto`` or a pace in (0, 1]."""
    try:
        return pace_value(text)
    except GraphError:
        raise argparse.ArgumentTypeError(
            f'expected auto or simulated seconds per wall second in (0, 1], got {text!r}'
        ) from None


def _interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def run(args):
    """Run the scenario through the graph; return 0, or 1 if the run failed its checks."""
    # SIGTERM and SIGHUP end the run like Ctrl-C, so the launcher always stops its processes.
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, _interrupt)
    scenario = load(args.scenario, args.duration)
    check_outputs(('--json', args.json, FILE), ('--plots', args.plots, DIRECTORY),
                  ('--record', args.record, NEW_DIRECTORY),
                  ('--run-dir', args.run_dir, NEW_DIRECTORY))
    text = scenario_yaml(args.scenario, scenario)
    with run_directory(args.run_dir, scenario.name, args.keep) as directory:
        status = run_checked(args, scenario, text, directory.path)
        directory.failed = status != 0
        return status


def run_checked(args, scenario, text, run_dir):
    """Run the graph in ``run_dir``, print the summary, check the bag; return the exit status."""
    external = None
    if args.external:
        external = External(dict.fromkeys(args.external), args.external_timeout)
    if args.mode != 'realtime' and (args.force_pace or args.pace != 'auto'):
        raise CliError(f'--pace: expected a realtime run (--mode realtime), got --mode '
                       f'{args.mode}')
    if args.force_pace and args.pace == 'auto':
        raise CliError('--force-pace: expected an explicit --pace R to insist on, got auto')
    with progress(args, round(scenario.duration_s / scenario.control_period_s), 'periods',
                  scenario.name, RUN_BAR) as bar:
        outcome = run_through_graph(scenario, args.mode, layout=args.containers,
                                    record=args.record, external=external, run_dir=run_dir,
                                    scenario_text=text, timeout_s=args.timeout,
                                    foxglove_port=args.foxglove, discovery=args.discovery,
                                    progress=bar, say=lambda line: echo(bar, line),
                                    pace=args.pace, force_pace=args.force_pace)
    wall_s, timing, health = outcome.wall_s, outcome.timing, outcome.health
    verdict = outcome.pace
    report = dict(outcome.summary)
    report['wall_time_s'] = wall_s
    report['timing'] = timing  # start-up, run wall time, memory: the run's, not a metric
    if verdict is not None:
        report['pace'] = verdict.as_dict()
        if verdict.invalid and report['collision']:
            report['collision_cause'] = 'machine'
    print(format_summary(report))
    if verdict is not None:
        print(verdict.line())
        if verdict.invalid and report['collision']:
            print("collision cause       the machine's: the run slipped, it measured the machine, "
                  'not the controller')
    print(f'wall time {wall_s:.1f} s, real-time factor {report["duration_s"] / wall_s:.2f}')
    print(format_timing(report['duration_s'], timing))
    if outcome.refused:
        report['refused_messages'] = outcome.refused
        print(format_refused(outcome.refused))
    if health is not None:
        report['health'] = {**health.as_dict(),
                            'line': format_health(health, args.external or ())}
        print(report['health']['line'])
    if args.json:
        print(f'summary: {write_json(args.json, report)}')
    if args.plots:
        from platoon_ros.report.plots import plot_run
        for path in plot_run(outcome.sim_result, scenario, args.plots):
            print(f'plot: {path}')
    if args.record:
        bag = BagReader(args.record)
        print(f'bag: {args.record}: {bag.message_count} messages on {len(bag.topics)} topics')
        for problem in outcome.bag_problems:
            print(f'platoon run: error: the bag is incomplete: {problem}', file=sys.stderr)
        if outcome.bag_problems:
            return 1
    for problem in outcome.external_problems:
        print(f'platoon run: error: {problem}', file=sys.stderr)
    if outcome.external_problems:
        return 1
    if verdict is not None and verdict.invalid:
        print(f'platoon run: error: {verdict.line()}', file=sys.stderr)
        return ExitStatus.INVALID
    if args.strict and health is not None and health.degraded:
        print('platoon run: error: the run degraded (--strict)', file=sys.stderr)
        return 1
    if args.strict and report['collision']:
        print(f'platoon run: error: follower {report["collision_follower"]} collided at t = '
              f'{report["collision_time_s"]:.3f} s (--strict)', file=sys.stderr)
        return 1
    return 0


def format_refused(refused):
    """One line: the messages the nodes refused from publishers outside the run's plan."""
    per_node = ', '.join(f'{name.rpartition("/")[2]} {count}'
                         for name, count in sorted(refused.items()))
    return (f'refused messages     {sum(refused.values())} from publishers outside the '
            f"run's plan ({per_node})")


def format_timing(duration_s, timing):
    """
    Return the stdout line of a run's start-up.

    Real-time factor after it and resident memory.
    """
    run_s = timing['run_wall_s']
    line = (
        f'start-up {timing["startup_s"]:.1f} s (launch to period 0), then real-time factor '
        f'{duration_s / run_s:.2f}'
        if run_s > 0
        else f'start-up {timing["startup_s"]:.1f} s'
    )
    if 'tick_wall_s' in timing:  # realtime: period 0 to the last period, then the run's end
        ticks_s = timing['tick_wall_s']
        line += f' ({ticks_s:.1f} s of ticks, then {run_s - ticks_s:.1f} s to the end of the run)'
    rss = sorted(timing['resident_mib'].values())
    if rss:
        pss = sum(timing['proportional_mib'].values())
        line += (
            f'; resident memory of {len(rss)} processes: median {rss[len(rss) // 2]:.0f} MiB, '
            f'max {rss[-1]:.0f} MiB (shared libraries counted in each; proportional set, total '
            f'{pss / 1024:.2f} GiB)'
        )
    return line

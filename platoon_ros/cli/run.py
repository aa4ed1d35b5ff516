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
publishes platoon topics while it runs stops it (exit status 2). A realtime run ends its summary
with one ``health:`` line. To restart a killed node of a realtime run: ``platoon rejoin RUN_DIR
NODE``.

Exit status: 0 when the run ran and its checks passed; a collision is a result of the scenario
(the summary's ``collision`` line, as in ``platoon sim``), not a failure, unless ``--strict``. 1
when a check failed: a recorded bag incomplete, an external node that broke the protocol, or with
``--strict`` a collision or a realtime run that degraded. 2 for bad input, a run that could not
start or whose node failed (the plant's ``STALLED:`` or ``PROTOCOL:`` verdicts among them, with the
node's log), and a node on the run's domain that it did not start. 130 after Ctrl-C.

Processes: one per node (``--per-node``), or the plan in containers (``--containers N``, each a
process holding several nodes; ``--composed`` is one). By default a large plan (see --per-node)
runs in one container per core, a smaller one a process per node. Discovery: simple discovery
connects at most 32 participants on one host, so a run with more (or ``--discovery server``) starts
a Fast DDS discovery server of its own, and stops it with the run; the start line says which. The
run prints its start-up (launch to period 0), the real-time factor from period 0 to the end and the
resident memory of its processes.
"""
import argparse
from collections import Counter
from contextlib import contextmanager, ExitStack
import os
from pathlib import Path
import re
import shutil
import signal
import sys
import tempfile
import time
from typing import NamedTuple
import uuid

from platoon_ros.bag.reader import BagReader
from platoon_ros.cli.common import (add_subcommand, CliError, format_health, format_summary, load,
                                    resolve_scenario, scenario_dirs, write_json)
from platoon_ros.cli.discovery import (
    choose,
    clean_shared_memory,
    CLIENT_VARIABLES,
    Discovery,
    DiscoveryServer,
    live_pid16s,
    participant_process,
    server_port,
)
from platoon_ros.cli.external import External, EXTERNAL_TIMEOUT_S
from platoon_ros.cli.launcher import Launcher, RunError
from platoon_ros.cli.outputs import check_outputs, DIRECTORY, FILE, NEW_DIRECTORY
from platoon_ros.cli.plan import container_plans, node_plan, recorder_spec
from platoon_ros.cli.progress import add_quiet_option, echo, progress
from platoon_ros.cli.record import missing_messages, relay_lag_periods
from platoon_ros.cli.recorded import plant_output
from platoon_ros.cli.ros_env import allocate_domain_id, ros_environment
from platoon_ros.core.health import PLANT_STATUS, run_health
from platoon_ros.core.lane import periods_in_lane
from platoon_ros.core.metrics import summary
from platoon_ros.core.scenario import read_raw
from platoon_ros.core.simulator import result_from_truth
from platoon_ros.core.timing import MODES, Timing
import yaml

#: The plant's record of the run in the run directory (its ``output_path``: a bag,
#: platoon_ros.nodes.plant).
PLANT_OUTPUT = 'ground_truth'
#: The progress bar of a run: periods, time left, real-time factor.
RUN_BAR = ('{desc} {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt}{unit} [{elapsed}<{remaining}'
           '{postfix}]')
#: How long the graph may take to connect (s, wall), and how much longer for each process of the
#: run: on 2 cores each process takes about a second of CPU to start (Python, rclpy, discovery).
CONNECT_TIMEOUT_S = 60.0
CONNECT_PER_PROCESS_S = 1.5
#: How often a run reads its processes' peak resident memory (s, wall).
MEMORY_SAMPLE_S = 2.0
#: The largest plan (nodes) that runs a process per node by default; a larger one runs in one
#: container per core.
PER_NODE_LIMIT = 28
#: How long ``platoon run`` listens on a new domain for nodes of other runs before the plant may
#: start (s, wall), while its own nodes start (which takes longer): discovery takes milliseconds on
#: a quiet machine, a second or more on a loaded one (the run's own check,
#: :meth:`RunMonitor.watch`, catches what this misses).
PROBE_S = 2.0
#: How many leased domains ``platoon run`` tries before it gives up on finding one without foreign
#: nodes.
DOMAIN_ATTEMPTS = 3
#: How often a running run looks for foreign nodes, and how long one must last to stop the run (s,
#: wall).
FOREIGN_CHECK_S = 1.0
FOREIGN_GRACE_S = 3.0
#: How long a publisher whose node name DDS has not resolved yet (rmw's ``_NODE_NAME_UNKNOWN_``:
#: its participant's ROS discovery info is still on its way, seconds on a loaded machine, as with a
#: vehicle restarted by platoon rejoin) may stay unnamed before it stops the run (s, wall).
NAMELESS_GRACE_S = 10.0
#: The node name rmw gives an endpoint whose node is not known yet.
NAMELESS = '_NODE_NAME_UNKNOWN_'
#: The port of ``--foxglove`` without a value: Foxglove's default (its WebSocket connection's).
FOXGLOVE_PORT = 8765
#: How long the end of the run may take to reach the nodes still there before platoon run leaves
#: the domain (s, wall).
END_ACK_TIMEOUT_S = 1.0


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
    add_quiet_option(p)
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


class RunDirectory:
    """
    The run directory of a ``platoon run`` (:func:`run_directory`).

    ``path`` is where it is, ``failed`` whether the run failed (True until the run says otherwise).
    """

    def __init__(self, path):
        self.path = Path(path)
        self.failed = True


@contextmanager
def run_directory(given, scenario_name, keep=False):
    """
    Yield the :class:`RunDirectory` of ``platoon run``; remove a temporary one at the end.

    It is ``given`` (created by the run, kept), else a new temporary one
    (``platoon_<scenario>_XXXX`` in the system temp directory), removed at the end unless ``keep``,
    or the run failed once its nodes had started (their logs are there): then it is kept and said
    so on stderr. Ctrl-C is not a failure; any other exception is.
    """
    if given:
        yield RunDirectory(given)
        return
    directory = RunDirectory(tempfile.mkdtemp(prefix=f'platoon_{scenario_name}_'))
    try:
        yield directory
    except KeyboardInterrupt:
        directory.failed = False
        raise
    finally:
        if keep or (directory.failed and (directory.path / 'logs').is_dir()):
            print(f'platoon run: the run directory is kept: {directory.path}', file=sys.stderr)
        else:
            shutil.rmtree(directory.path, ignore_errors=True)


def run_checked(args, scenario, text, run_dir):
    """Run the graph in ``run_dir``, print the summary, check the bag; return the exit status."""
    statuses, timing = {}, {}
    external = None
    if args.external:
        external = External(dict.fromkeys(args.external), args.external_timeout)
    with progress(args, round(scenario.duration_s / scenario.control_period_s), 'periods',
                  scenario.name, RUN_BAR) as bar:
        result, wall_s = run_graph(scenario, args.mode, run_dir, containers=args.containers,
                                   record=args.record, scenario_text=text, timeout_s=args.timeout,
                                   statuses=statuses, progress=bar,
                                   foxglove_port=args.foxglove, external=external,
                                   discovery=args.discovery, timing=timing)
    report = summary(scenario, result)
    report['wall_time_s'] = wall_s
    report['timing'] = timing  # start-up, run wall time, memory: the run's, not a metric
    print(format_summary(report))
    print(f'wall time {wall_s:.1f} s, real-time factor {report["duration_s"] / wall_s:.2f}')
    print(format_timing(report['duration_s'], timing))
    health = run_health(statuses, scenario.n_vehicles) if args.mode == 'realtime' else None
    if health is not None:
        report['health'] = {**health.as_dict(), 'line': format_health(health)}
        print(report['health']['line'])
    if args.json:
        print(f'summary: {write_json(args.json, report)}')
    if args.plots:
        from platoon_ros.report.plots import plot_run
        for path in plot_run(result, scenario, args.plots):
            print(f'plot: {path}')
    if args.record:
        bag = BagReader(args.record)
        print(f'bag: {args.record}: {bag.message_count} messages on {len(bag.topics)} topics')
        periods = len(result.t) - 1
        in_lane = None
        if scenario.has_lane_events:
            in_lane = periods_in_lane(scenario.n_vehicles, scenario.outside, scenario.events,
                                      periods)
        lockstep = args.mode == 'lockstep'
        problems = missing_messages(bag, scenario.n_vehicles, periods, lockstep, in_lane,
                                    relay_lag_periods=relay_lag_periods(scenario, lockstep))
        for problem in problems:
            print(f'platoon run: error: the bag is incomplete: {problem}', file=sys.stderr)
        if problems:
            return 1
    for problem in external.problems if external else ():
        print(f'platoon run: error: {problem}', file=sys.stderr)
    if external and external.problems:
        return 1
    if args.strict and health is not None and health.degraded:
        print('platoon run: error: the run degraded (--strict)', file=sys.stderr)
        return 1
    if args.strict and report['collision']:
        print(f'platoon run: error: follower {report["collision_follower"]} collided at t = '
              f'{report["collision_time_s"]:.3f} s (--strict)', file=sys.stderr)
        return 1
    return 0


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
    rss = sorted(timing['resident_mib'].values())
    if rss:
        pss = sum(timing['proportional_mib'].values())
        line += (
            f'; resident memory of {len(rss)} processes: median {rss[len(rss) // 2]:.0f} MiB, '
            f'max {rss[-1]:.0f} MiB (shared libraries counted in each; proportional set, total '
            f'{pss / 1024:.2f} GiB)'
        )
    return line


def default_containers(plan_size, cpus=None):
    """
    Return the processes of a plan of ``plan_size`` nodes by default.

    0 (one per node) up to PER_NODE_LIMIT nodes, else one container per core.
    """
    return (
        0 if plan_size <= PER_NODE_LIMIT else max(1, min(cpus or os.cpu_count() or 1, plan_size))
    )


def run_graph(scenario, mode, run_dir, containers=None, record=None, scenario_text='',
              timeout_s=None, statuses=None, progress=None, foxglove_port=None, external=None,
              discovery='auto', timing=None):
    """
    Run ``scenario`` through the ROS graph on a ROS domain of its own.

    Returns the plant's ground truth as a SimResult and the wall time (s). What ``platoon run`` and
    ``platoon compare --ros`` do.

    The run gets a new run id, given to every node (``run_id``, platoon_ros.nodes.membership). Its
    domain is ``ROS_DOMAIN_ID`` if set, else a leased one (platoon_ros.cli.ros_env); a node the run
    did not start that publishes platoon topics there before the start (:meth:`RunMonitor.probe`)
    makes it move to another leased domain (said on stderr; an error with ``ROS_DOMAIN_ID`` set or
    after DOMAIN_ATTEMPTS domains), and one that does while it runs stops it
    (:meth:`RunMonitor.watch`).

    :param mode: ``lockstep`` or ``realtime``.
    :param run_dir: where the parameter files, logs and the plant's record (:data:`PLANT_OUTPUT`)
        go (created).
    :param containers: 0: one process per node; N: the plan in N containers (1: composed); None:
        :func:`default_containers`.
    :param record: a new bag directory to record the run into, or None.
    :param scenario_text: the scenario as YAML, published on /platoon/scenario for the run.
    :param timeout_s: give up after this long (s, wall); default from the duration.
    :param statuses: a dict to fill with the last /diagnostics status of each node (name -> its
        key/value pairs), for the run's health (platoon_ros.core.health), the plant's final one
        from its record; None: not kept.
    :param progress: a progress bar (platoon_ros.cli.progress) to move to the plant's period (from
        /clock in lockstep, its /diagnostics status in realtime), with the real-time factor; or
        None.
    :param foxglove_port: serve the live graph over the Foxglove WebSocket protocol on this port of
        127.0.0.1 for as long as the run lasts (platoon_ros.nodes.foxglove_bridge); None: not.
    :param external: the run's external vehicles (platoon_ros.cli.external.External), or None.
    :param discovery: ``auto``, ``simple`` or ``server`` (platoon_ros.cli.discovery.choose).
    :param timing: a dict to fill with ``startup_s`` (launch to period 0), ``run_wall_s`` (period 0
        to the end), ``resident_mib`` and ``proportional_mib`` (each process's peak resident memory
        and proportional set size, MiB), ``processes`` and ``discovery``; None: not kept.
    :raises CliError: the graph did not connect, a node failed, a foreign node took part, the run
        did not end in time, or the plant's record is not whole.
    """
    run_dir = Path(run_dir)
    truth_path = run_dir / PLANT_OUTPUT
    plan = node_plan(scenario, mode, output_path=truth_path, recorders=1 if record else 0,
                     external=tuple(external.vehicles) if external else ())
    plan = external.prepare(plan, scenario) if external else plan
    run_id = uuid.uuid4().hex[:12]
    recorder = recorder_spec(record, mode) if record else None
    timeout_s = timeout_s or (scenario.duration_s + 60.0 if mode == 'realtime' else 120.0 +
                              10.0 * scenario.duration_s)
    containers = default_containers(len(plan)) if containers is None else containers
    if containers:
        try:
            processes = len(container_plans(plan, containers))
        except ValueError as err:
            raise CliError(f'--containers {containers}: {err}') from None
    else:
        processes = len(plan)
    try:  # the run's processes, the recorder and the monitor
        kind = choose(discovery, processes + (1 if record else 0) + 1)
    except ValueError as err:
        raise CliError(f'--{err}') from None
    connect_timeout_s = CONNECT_TIMEOUT_S + CONNECT_PER_PROCESS_S * processes
    for spec in plan:  # a node waits for its run as long as platoon run waits for the graph
        spec.parameters.update(run_id=run_id, join_timeout_s=connect_timeout_s)
    layout = Layout(containers, processes, connect_timeout_s)
    fixed = os.environ.get('ROS_DOMAIN_ID')
    with ExitStack() as leases:
        for _ in range(1 if fixed else DOMAIN_ATTEMPTS):
            domain_id = int(fixed) if fixed else leases.enter_context(
                allocate_domain_id()).domain_id
            try:
                with discovery_of(kind, domain_id, run_dir / 'logs') as how:
                    monitor = RunMonitor(
                        how.environment(ros_environment(domain_id, _logging(run_dir)),
                                        super_client=True), domain_id, scenario_text, run_id)
                    monitor.discovery = how
                    try:
                        wall_s = _run_on_domain(monitor, scenario, mode, plan, recorder, run_dir,
                                                layout, timeout_s, foxglove_port, external, timing,
                                                progress)
                    finally:
                        if statuses is not None:
                            statuses.update(monitor.statuses)
                        monitor.close()
                break
            except ForeignNodes as err:
                found = (f'ROS domain {domain_id}: {_describe(err.foreign)}, not started by this '
                         'run')
            except RunError as err:
                raise CliError(f'{err}\n(logs in {run_dir / "logs"})') from None
            if fixed:
                raise CliError(
                    f'{found}; stop them or choose another domain (ROS_DOMAIN_ID={fixed})')
            print(f'platoon run: warning: {found}; moving to another ROS domain', file=sys.stderr)
        else:
            raise CliError(
                f'{DOMAIN_ATTEMPTS} ROS domains in a row had nodes of other runs on them; the '
                f'last: {found}'
            )
    output = plant_output(truth_path, scenario)
    if statuses is not None:
        statuses[PLANT_STATUS] = output.status
    return truth_result(scenario, output.truth, mode), wall_s


def _showing(watch, monitor, bar, scenario):
    """
    Return a step of ``launcher.wait``: ``watch``, then ``bar`` moved.

    The bar goes to the plant's period, with the real-time factor since the first period seen (run
    time over wall time: the start-up left out).
    """
    first = None  # (period, monotonic s) when the run was first seen going

    def step(duration_s):
        nonlocal first
        watch(duration_s)
        period = monitor.period(scenario.control_period_s)
        if period is None or period <= bar.n:
            return
        now = time.monotonic()
        if first is None:
            first = (period, now)
        elif now > first[1]:
            factor = (period - first[0]) * scenario.control_period_s / (now - first[1])
            bar.set_postfix_str(f'real-time factor {factor:.2f}', refresh=False)
        bar.update(period - bar.n)
    return step


def _logging(run_dir):
    """
    Return the environment of a run's processes with their ROS log files in the run directory.

    ``RUN_DIR/logs/ros`` (rcl writes a file per process, into ~/.ros/log by default), unless
    ROS_LOG_DIR says where.
    """
    log_dir = os.environ.get('ROS_LOG_DIR', str(run_dir / 'logs' / 'ros'))
    return {**os.environ, 'ROS_LOG_DIR': log_dir}


class ForeignNodes(Exception):
    """
    Nodes this run did not start publish platoon topics on its domain before its start.

    :param foreign: ``{fqn: topics}`` (:meth:`RunMonitor.foreign_publishers`).
    """

    def __init__(self, foreign):
        super().__init__(_describe(foreign))
        self.foreign = foreign


class Layout(NamedTuple):
    """
    How a run's nodes are placed.

    :param containers: 0: one process per node; N: the plan in N containers.
    :param processes: how many processes the plan runs in.
    :param connect_timeout_s: how long the graph may take to connect (s, wall).
    """

    containers: int
    processes: int
    connect_timeout_s: float


@contextmanager
def discovery_of(kind, domain_id, log_dir):
    """
    Yield the Discovery of a run on ``domain_id``; with ``kind`` ``server``, its server running.

    The discovery server (platoon_ros.cli.discovery) listens on the domain's port from before the
    monitor joins until after it has left, its output in ``<log_dir>/discovery_server.log``.
    """
    how = Discovery(kind, port=server_port(domain_id) if kind == 'server' else 0)
    if kind != 'server':
        yield how
        return
    # What the clean-up did, said as what it is: a line of fastdds's own would read as the run's.
    print('shared memory: the Fast DDS ports that dead processes left (a new participant would '
          f'block on them) removed before the discovery server starts: {clean_shared_memory()}',
          flush=True)
    server = DiscoveryServer(how, ros_environment(domain_id),
                             Path(log_dir) / 'discovery_server.log')
    try:
        server.start()
    except (OSError, RuntimeError) as err:
        raise CliError(str(err)) from None
    try:
        yield how
    finally:
        server.stop()


@contextmanager
def _ending(monitor):
    """
    End the run on /platoon/run on leaving the block, also on failure.

    Inside the launcher's block, so that the nodes hear it and leave by themselves before they are
    stopped.
    """
    try:
        yield
    finally:
        monitor.end()


def _run_on_domain(monitor, scenario, mode, plan, recorder, run_dir, layout, timeout_s,
                   foxglove_port=None, external=None, timing=None, progress=None):
    """
    Run ``plan`` on ``monitor``'s domain; the wall time (s).

    Its nodes start at once, while the monitor listens for nodes of other runs: the plant starts
    the run only once the monitor has said that it is ready (the monitor is among its
    ``ready_nodes``), after :data:`PROBE_S` and once it sees every node of the plan, so that a
    leftover of the same name as one of them shows as a second one.

    :raises ForeignNodes: found before the start (the nodes are stopped; another domain may do).
    :raises RunError: the graph did not connect, a node failed, a foreign node took part.
    """
    plant_spec = plan[0]
    plant_spec.parameters['ready_nodes'] = [*plant_spec.parameters['ready_nodes'], monitor.fqn]
    containers = layout.containers
    how = (f'{containers} container{"s" if containers > 1 else ""}' if containers
           else 'a process per node')
    env = monitor.discovery.environment(ros_environment(monitor.domain_id, _logging(run_dir)))
    super_env = monitor.discovery.environment(env, super_client=True)
    header = (
        f'{scenario.name}: {len(plan)} nodes in {how}, {mode}, ROS domain {monitor.domain_id}, '
        f'{monitor.discovery.describe()}, run {monitor.run_id}, run dir {run_dir}')
    if progress is None:
        print(header, flush=True)
    else:
        echo(progress, header)
    bridge = None if foxglove_port is None else monitor.serve_foxglove(foxglove_port)
    started = time.monotonic()
    try:
        with Launcher(plan, env, run_dir, containers=containers, recorder=recorder,
                      super_env=super_env) as launcher, _ending(monitor):
            monitor.expect(plan + ([recorder] if recorder else []), launcher.processes)
            if external:
                started += external.join(plan, scenario, env, monitor, launcher)
            plant = launcher.process_of(plan[0].fqn)
            monitor.probe(launcher, plan, layout.connect_timeout_s)
            monitor.wait_for_start(launcher, plant, layout.connect_timeout_s)
            period0 = time.monotonic()
            # In realtime the plant's watchdog brakes a vehicle whose node is gone and the run goes
            # on.
            tolerated = [name for name in launcher.processes if name not in (plant, 'recorder')] \
                if mode == 'realtime' and not containers else []
            watch = external.watch(monitor, mode, launcher) if external else monitor.watch
            if progress is not None:
                watch = _showing(watch, monitor, progress, scenario)
            launcher.sample_memory()
            sampled = [time.monotonic()]

            def step(duration_s):
                watch(duration_s)
                if time.monotonic() - sampled[0] >= MEMORY_SAMPLE_S:
                    sampled[0] = time.monotonic()
                    launcher.sample_memory()

            status = launcher.wait(plant, timeout_s, tolerated=tolerated, step=step)
            if timing is not None:
                timing.update(startup_s=period0 - started, run_wall_s=time.monotonic() - period0,
                              processes=layout.processes, discovery=monitor.discovery.kind,
                              resident_mib=launcher.resident_mib(),
                              proportional_mib=launcher.proportional_mib())
            monitor.settle()
            monitor.end()
            if external:
                external.finish(monitor, launcher)
            if status != 0:
                raise RunError(
                    f'the plant exited with status {status}:\n{launcher.log_tail(plant)}')
    finally:
        if bridge is not None:
            bridge.close()
    return time.monotonic() - started


def _describe(foreign):
    """``{fqn: topics}`` of foreign publishers as one phrase."""
    return '; '.join(
        f'node {fqn} publishes {", ".join(topics[:3])}{", ..." if len(topics) > 3 else ""}'
        for fqn, topics in sorted(foreign.items()))


class RunMonitor:
    """
    The launcher's own node on the run's domain.

    It announces the run, sees the start, keeps the nodes' statuses and watches for nodes the run
    did not start.

    It publishes the scenario as YAML, latched on /platoon/scenario, and the run (its id,
    ``running``, then ``ended``: :meth:`end`) latched on /platoon/run, for as long as the run lasts
    (a recorder joining at any time records them; the nodes of the run follow /platoon/run,
    platoon_ros.nodes.membership). :meth:`wait_for_start` waits for the plant's /plant/start_time:
    the graph is connected. :meth:`watch` keeps the last /diagnostics status of each node in
    :attr:`statuses` and stops the run when a node it did not start publishes platoon topics.
    """

    def __init__(self, env, domain_id, scenario_yaml, run_id):
        os.environ.update({
            k: env[k]
            for k in ('AMENT_PREFIX_PATH', 'RMW_IMPLEMENTATION', 'FASTDDS_DEFAULT_PROFILES_FILE',
                      'FASTRTPS_DEFAULT_PROFILES_FILE', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
                      'ROS_LOG_DIR')
        })
        for name in CLIENT_VARIABLES:  # the discovery of this run's domain, none other
            os.environ.pop(name, None)
            if name in env:
                os.environ[name] = env[name]
        self.discovery = Discovery('simple')
        from diagnostic_msgs.msg import KeyValue
        from platoon_ros.nodes import _cdr
        from platoon_ros.nodes import interfaces as ifc
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.task import Future
        from std_msgs.msg import String
        self._stamp_ns = _cdr.stamp_ns
        self._rclpy, self._ifc, self._key_value = rclpy, ifc, KeyValue
        self.domain_id, self.run_id = domain_id, run_id
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f'platoon_run_{run_id}', context=self.context)
        self.fqn = self.node.get_fully_qualified_name()
        self.node.create_publisher(String, ifc.SCENARIO,
                                   ifc.LATCHED_QOS).publish(String(data=scenario_yaml))
        self._run_pub = self.node.create_publisher(KeyValue, ifc.RUN, ifc.RUN_QOS)
        # This host's id in Fast DDS GUIDs, from this node's own publisher (None: another RMW).
        own = next((participant_process(info.endpoint_gid)
                    for info in self.node.get_publishers_info_by_topic(ifc.RUN)
                    if info.node_name == self.node.get_name()), None)
        self._host = None if own is None else own[0]
        self._run_pub.publish(KeyValue(key=run_id, value=ifc.RUN_RUNNING))
        self._ended = False
        self._started = []
        self.node.create_subscription(ifc.MESSAGE_TYPES[ifc.START_TIME], ifc.START_TIME,
                                      self._started.append, ifc.LATCHED_QOS)
        self._allowed = Counter({self.fqn: 1})
        self._processes = {}  # the launcher's (:meth:`expect`)
        # fqn -> announcements of this run (a restarted node announces again)
        self._ready = Counter()
        self._expected_ready = []
        self.node.create_subscription(KeyValue, ifc.READY, self._on_ready, ifc.READY_QOS)
        self.statuses = {}
        self.node.create_subscription(ifc.MESSAGE_TYPES[ifc.DIAGNOSTICS], ifc.DIAGNOSTICS,
                                      self._on_diagnostics, ifc.DIAGNOSTICS_QOS)
        # The lockstep plant's sim time, for the progress: best effort, the newest tick only, so
        # that it never holds the plant back.
        self.clock_ns = None
        newest = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.node.create_subscription(ifc.MESSAGE_TYPES[ifc.CLOCK], ifc.CLOCK, self._on_clock,
                                      newest, raw=True)
        self._suspects = {}       # fqn -> since when (s, monotonic) it has looked foreign
        self._next_check_s = 0.0
        self._record = re.compile(ifc.RECORD_REGEX)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        # spin() runs the callbacks of a given time: a future that never completes
        self._never = Future()

    def _on_ready(self, msg):
        if msg.value == self.run_id:
            self._ready[msg.key] += 1

    def _on_clock(self, data):
        self.clock_ns = self._stamp_ns(data)

    def period(self, period_s):
        """
        Return the plant's current period as last heard, None before any.

        It comes from /clock in lockstep, from the plant's status on /diagnostics (once a second of
        run time) in realtime.
        """
        if self.clock_ns is not None:
            return self.clock_ns // self._ifc.seconds_to_ns(period_s)
        period = (self.statuses.get(PLANT_STATUS) or {}).get('period')
        return None if period is None else int(period)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            self.statuses[status.name] = {kv.key: kv.value for kv in status.values}

    def serve_foxglove(self, port):
        """
        Serve the run's topics to Foxglove on ``port`` from this node while it spins.

        Returns a :class:`~platoon_ros.nodes.foxglove_bridge.FoxgloveBridge`, to close at the end.

        :raises CliError: the port cannot be listened on.
        """
        from platoon_ros.nodes.foxglove_bridge import FoxgloveBridge
        try:
            bridge = FoxgloveBridge(self.node, port)
        except OSError as err:
            raise CliError(str(err)) from None
        print(f'foxglove: {bridge.url} (in Foxglove: Open connection, Foxglove WebSocket)',
              flush=True)
        return bridge

    def spin(self, duration_s):
        """Run the monitor's callbacks for ``duration_s`` (s)."""
        self.executor.spin_until_future_complete(self._never, timeout_sec=duration_s)

    def expect(self, specs, processes):
        """
        Take the nodes (NodeSpecs) and processes this run starts: they may publish platoon topics.

        The plant's ``ready_nodes`` must say they are ready before the run starts. ``processes``:
        the launcher's ``{name: Popen}``, read at each check (platoon rejoin's are not in it).
        """
        self._processes = processes
        self._allowed.update(spec.fqn for spec in specs)
        self._expected_ready = [
            fqn for spec in specs for fqn in spec.parameters.get('ready_nodes', [])
        ]

    def not_ready(self):
        """Return the nodes the plant waits for that have not said on /platoon/ready so."""
        return [fqn for fqn in self._expected_ready if not self._ready[fqn]]

    def foreign_publishers(self):
        """
        Return ``{fqn: topics}`` of the nodes of platoon topics that this run did not start.

        Those that publish platoon topics (interfaces.RECORD_REGEX) in more instances than this
        run started (or restarted: each instance says it is ready for this run). A publisher
        whose node is not named yet counts only if its participant's process on this host (its
        GUID, platoon_ros.cli.discovery.participant_process) is alive and none of this run's
        (:meth:`expect`): a node of this run being discovered is not foreign, nor what Fast DDS
        still knows of a process that has ended (until its participant's lease runs out; it takes
        no part). One on another host counts after its grace, as before it is named.
        """
        instances = {}
        alive = own = None  # low 16 bits of pids, read once a call when a publisher is nameless
        for topic, _ in self.node.get_topic_names_and_types():
            if not self._record.fullmatch(topic):
                continue
            names = []
            for info in self.node.get_publishers_info_by_topic(topic):
                process = participant_process(info.endpoint_gid)
                if info.node_name == NAMELESS and process is not None and process[0] == self._host:
                    if alive is None:
                        alive = live_pid16s()
                        own = {pid & 0xFFFF for pid in [os.getpid(), *(
                            proc.pid for proc in self._processes.values())]}
                    if process[1] not in alive or process[1] in own:
                        continue
                names.append(f"{info.node_namespace.rstrip('/')}/{info.node_name}")
            for fqn, count in Counter(names).items():
                if count > max(self._allowed[fqn], self._ready[fqn]):
                    instances.setdefault(fqn, []).append(topic)
        return instances

    def watch(self, duration_s=0.05):
        """
        Spin for ``duration_s`` (s) and, once a second, look for foreign nodes.

        Raise :class:`RunError` naming one that has published platoon topics for FOREIGN_GRACE_S,
        or NAMELESS_GRACE_S while its name is unknown (it is being discovered; a restarted node's
        old instance also outlives it until its DDS lease ends).
        """
        self.spin(duration_s)
        now = time.monotonic()
        if now < self._next_check_s:
            return
        self._next_check_s = now + FOREIGN_CHECK_S
        foreign = self.foreign_publishers()
        if not self._started:
            # While the graph starts, a discovery server tells the monitor of endpoints seconds
            # before their nodes' names arrive (ros_discovery_info; 40 processes and more on a
            # loaded machine): a nameless publisher is a suspect once the run has started.
            foreign = {fqn: topics for fqn, topics in foreign.items() if NAMELESS not in fqn}
        self._suspects = {fqn: self._suspects.get(fqn, now) for fqn in foreign}
        lasting = {
            fqn: topics
            for fqn, topics in foreign.items() if now -
            self._suspects[fqn] >= (NAMELESS_GRACE_S if NAMELESS in fqn else FOREIGN_GRACE_S)
        }
        if lasting:
            raise RunError(
                f'{_describe(lasting)}: this run did not start it; stopping the run (a node left '
                'over '
                f'from another run, or restarted without platoon rejoin?)')

    def settle(self):
        """
        At the end of the run.

        Keep watching while a node still looks foreign, until it is known to be the run's or gone
        (or :meth:`watch` raises), so that a run shorter than the grace does not end with a foreign
        node unnoticed.
        """
        self._next_check_s = 0.0
        self.watch()
        while self._suspects:
            self.watch(FOREIGN_CHECK_S)

    def probe(self, launcher, plan, timeout_s=CONNECT_TIMEOUT_S):
        """
        Before the start, while the nodes of ``plan`` start.

        Listen for :data:`PROBE_S`, until each of them has said it is ready and until every
        publisher's node is named (the run's own nodes are nameless for a moment as they are
        discovered; for at most NAMELESS_GRACE_S, the rest is :meth:`watch`'s), then say that this
        monitor is ready (the plant waits for it) unless a node the run did not start publishes
        platoon topics.

        :raises ForeignNodes: naming those nodes.
        :raises RunError: a node failed, or not every node was ready within ``timeout_s`` (s,
            wall).
        """
        expected = {spec.fqn for spec in plan if spec.fqn in plan[0].parameters['ready_nodes']}
        earliest, deadline = time.monotonic() + PROBE_S, time.monotonic() + timeout_s
        named_by = None
        while True:
            self.spin(0.05)
            launcher.check_alive()
            now = time.monotonic()
            missing = sorted(fqn for fqn in expected if not self._ready[fqn])
            if not missing and now >= earliest:
                foreign = self.foreign_publishers()
                named_by = named_by or now + NAMELESS_GRACE_S
                if not any(NAMELESS in fqn for fqn in foreign) or now > named_by:
                    break
            if now > deadline:
                raise RunError(
                    f'the graph did not connect within {timeout_s:g} s: not ready: '
                    f'{", ".join(missing)}'
                )
        # A publisher still nameless (a discovery server can tell of endpoints long before their
        # names, with many processes) is left to :meth:`watch`, once the run has started.
        foreign = {fqn: topics for fqn, topics in foreign.items() if NAMELESS not in fqn}
        if foreign:
            raise ForeignNodes(foreign)
        self.node.create_publisher(self._key_value, self._ifc.READY, self._ifc.READY_QOS).publish(
            self._key_value(key=self.fqn, value=self.run_id))

    def wait_for_start(self, launcher, plant, timeout_s=CONNECT_TIMEOUT_S):
        """Wait until the plant announces its start (or has already ended the run)."""
        deadline = time.monotonic() + timeout_s
        while not self._started:
            if launcher.processes[plant].poll() == 0:
                # the run was over before the announcement reached us (e.g. an early collision)
                return
            launcher.check_alive()
            if time.monotonic() > deadline:
                missing = self.not_ready()
                waiting = (
                    f'{len(missing)} of {len(self._expected_ready)} nodes have not said they are '
                    f'ready (their endpoints are not all matched): {", ".join(missing[:10])}'
                    f'{" ..." if len(missing) > 10 else ""}'
                    if missing
                    else 'every node said it is ready; the plant waits for its own endpoints'
                )
                raise RunError(
                    f'the graph did not connect within {timeout_s:g} s: {waiting}; last lines of '
                    f'{plant}:\n{launcher.log_tail(plant)}'
                )
            self.watch()

    def end(self):
        """
        Say on /platoon/run that the run has ended (once).

        The nodes that are still there leave.
        """
        if self._ended:
            return
        self._ended = True
        self._run_pub.publish(self._key_value(key=self.run_id, value=self._ifc.RUN_ENDED))

    def close(self):
        """
        End the run if that was not said yet.

        And leave the domain once the nodes have heard it.
        """
        self.end()
        self._run_pub.wait_for_all_acked(self._rclpy.duration.Duration(seconds=END_ACK_TIMEOUT_S))
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def scenario_yaml(name_or_path, scenario):
    """
    Return the scenario as one YAML document.

    ``extends`` resolved, the duration override applied.
    """
    raw = read_raw(resolve_scenario(name_or_path), scenario_dirs())
    raw.pop('extends', None)
    raw['duration_s'] = scenario.duration_s
    return yaml.safe_dump(raw, sort_keys=False)


def truth_result(scenario, truth, mode):
    """
    Return the SimResult of a graph run's ground truth.

    Return the SimResult of a graph run's ground truth.

    Return the SimResult of a graph run's ground truth.

    Return the SimResult of a graph run's ground truth.

    The SimResult of a graph run's ground truth (platoon_ros.cli.recorded.GroundTruth: y, v and the
    commanded u of every period): :func:`~platoon_ros.core.simulator.result_from_truth`, as
    ``platoon sim`` and ``platoon report`` compute theirs.
    """
    return result_from_truth(scenario, truth.t, truth.y, truth.v, truth.u, mode=f'graph-{mode}')

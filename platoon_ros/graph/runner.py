"""
A scenario through the ROS graph on a ROS domain of its own: :func:`run_graph`.

The run gets a run id and a domain without nodes of other runs, its discovery (simple, or a
discovery server of its own), its processes (platoon_ros.graph.launcher) and its monitor
(platoon_ros.graph.monitor), and ends with the plant's record read back as the run's ground truth.
"""
from contextlib import contextmanager, ExitStack
import os
from pathlib import Path
import sys
import time
import uuid

from platoon_ros.core.health import PLANT_STATUS
from platoon_ros.graph.clock import showing
from platoon_ros.graph.discovery import (choose, clean_shared_memory, Discovery, DiscoveryServer,
                                         server_port)
from platoon_ros.graph.domains import allocate_domain_id
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.exit_status import RunFailed
from platoon_ros.graph.foreign import describe, ForeignNodes
from platoon_ros.graph.launcher import Launcher, RunError
from platoon_ros.graph.layout import choose_layout
from platoon_ros.graph.monitor import RunMonitor
from platoon_ros.graph.plan import node_plan, recorder_spec
from platoon_ros.graph.recorded import plant_output
from platoon_ros.graph.result import truth_result
from platoon_ros.graph.ros_env import ros_environment
from platoon_ros.nodes import shutdown

#: The plant's record of the run in the run directory (its ``output_path``: a bag,
#: platoon_ros.nodes.plant).
PLANT_OUTPUT = 'ground_truth'
#: How often a run reads its processes' peak resident memory (s, wall) ...
MEMORY_SAMPLE_S = 2.0
#: ... and their proportional set size, which costs the machine more to read
#: (Launcher.sample_memory; read at period 0 too, when a node process has nearly all its memory).
PROPORTIONAL_SAMPLE_S = 10.0
#: How often ``platoon run`` checks its processes and the monitor's roles while a run goes (s,
#: wall): in lockstep its run's wall time ends at that check; in realtime (the ticks' real-time
#: factor is the plant's own) nothing it watches needs more than a few checks a second (the
#: foreign-node watch looks once a second, the progress moves once a second of run time), and
#: each check wakes the monitor's Python executor on a machine the nodes need.
POLL_S = {'lockstep': 0.05, 'realtime': 0.2}
#: How many leased domains a run tries before it gives up on finding one without foreign nodes.
DOMAIN_ATTEMPTS = 3


def run_graph(scenario, mode, run_dir, containers=None, record=None, scenario_text='',
              timeout_s=None, statuses=None, progress=None, foxglove_port=None, external=None,
              discovery='auto', timing=None, say=None, pace=1.0, detections=None, settled=None):
    """
    Run ``scenario`` through the ROS graph on a ROS domain of its own.

    Returns the plant's ground truth as a SimResult and the wall time (s). What ``platoon run`` and
    ``platoon compare --ros`` do.

    The run gets a new run id, given to every node (``run_id``, platoon_ros.nodes.membership). Its
    domain is ``ROS_DOMAIN_ID`` if set, else a leased one (platoon_ros.graph.domains); a node the
    run did not start that publishes platoon topics there before the start
    (:meth:`RunMonitor.probe`) makes it move to another leased domain (said on stderr; an error
    with ``ROS_DOMAIN_ID`` set or after DOMAIN_ATTEMPTS domains), and one that does while it runs
    stops it (:meth:`RunMonitor.watch`).

    :param mode: ``lockstep`` or ``realtime``.
    :param run_dir: where the parameter files, logs and the plant's record (:data:`PLANT_OUTPUT`)
        go (created).
    :param containers: 0: one process per node; N: the plan in N containers (1: composed); None:
        platoon_ros.graph.layout.default_containers.
    :param record: a new bag directory to record the run into, or None.
    :param scenario_text: the scenario as YAML, published on /platoon/scenario for the run.
    :param timeout_s: give up after this long (s, wall); default from the duration.
    :param statuses: a dict to fill with the last /diagnostics status of each node (name -> its
        key/value pairs), for the run's health (platoon_ros.core.health), the plant's final one
        from its record; None: not kept.
    :param progress: a progress bar (tqdm's interface) to move to the plant's period (from
        /clock in lockstep, its /diagnostics status in realtime), with the real-time factor; or
        None.
    :param foxglove_port: serve the live graph over the Foxglove WebSocket protocol on this port of
        127.0.0.1 for as long as the run lasts (platoon_ros.nodes.foxglove_bridge); None: not.
    :param external: the run's external vehicles (platoon_ros.graph.external.External), or None.
    :param discovery: ``auto``, ``simple`` or ``server`` (platoon_ros.graph.discovery.choose).
    :param timing: a dict to fill with ``startup_s`` (launch to period 0), ``run_wall_s`` (period 0
        to the end), ``resident_mib`` and ``proportional_mib`` (each process's peak resident memory
        and proportional set size, MiB), ``processes`` and ``discovery``; None: not kept.
    :param say: prints a line of the run's on stdout (its start line); None: ``print``. The
        command line's draws it above its progress bar.
    :param pace: a realtime run's simulated seconds per wall second (platoon_ros.core.pacing).
    :param detections: a dict to fill with the own-sensor detections each follower reported on
        /diagnostics (name -> ``[(period, residual, threshold)]``,
        platoon_ros.graph.diagnostics.detections_of); None: not kept.
    :param settled: a pair (period, dict): fill the dict with the first /diagnostics status of each
        node at or after that period (name -> its key/value pairs; a warm-up's counts leave out
        those of its start, platoon_ros.graph.pace); None: not kept.
    :raises GraphError: the graph did not connect, a node failed, a foreign node took part, the run
        did not end in time, or the plant's record is not whole.
    """
    run_dir = Path(run_dir)
    truth_path = run_dir / PLANT_OUTPUT
    plan = node_plan(scenario, mode, output_path=truth_path, recorders=1 if record else 0,
                     external=tuple(external.vehicles) if external else (), pace=pace)
    plan = external.prepare(plan, scenario) if external else plan
    run_id = uuid.uuid4().hex[:12]
    recorder = recorder_spec(record, mode, pace) if record else None
    timeout_s = timeout_s or (scenario.duration_s / pace + 60.0 if mode == 'realtime' else 120.0 +
                              10.0 * scenario.duration_s)
    layout = choose_layout(plan, containers)
    try:  # the run's processes, the recorder and the monitor
        kind = choose(discovery, layout.processes + (1 if record else 0) + 1)
    except ValueError as err:
        raise GraphError(f'--{err}') from None
    for spec in plan:  # a node waits for its run as long as platoon run waits for the graph
        spec.parameters.update(run_id=run_id, join_timeout_s=layout.connect_timeout_s)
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
                    if settled is not None:
                        monitor.diagnostics.settle_period = settled[0]
                    try:
                        wall_s = _run_on_domain(monitor, scenario, mode, plan, recorder, run_dir,
                                                layout, timeout_s, foxglove_port, external, timing,
                                                progress, say or print)
                    finally:
                        if statuses is not None:
                            statuses.update(monitor.statuses)
                        if detections is not None:
                            detections.update(monitor.diagnostics.detections)
                        if settled is not None:
                            settled[1].update(monitor.diagnostics.settled)
                        # bounded: a DDS teardown that deadlocks is left behind (nodes.shutdown)
                        shutdown.within(monitor.close, "the run monitor's DDS teardown")
                break
            except ForeignNodes as err:
                found = (f'ROS domain {domain_id}: {describe(err.foreign)}, not started by this '
                         'run')
            except RunError as err:
                raise RunFailed.of(f'{err}\n(logs in {run_dir / "logs"})') from None
            if fixed:
                raise RunFailed(
                    f'{found}; stop them or choose another domain (ROS_DOMAIN_ID={fixed})')
            print(f'platoon run: warning: {found}; moving to another ROS domain', file=sys.stderr)
        else:
            raise RunFailed(
                f'{DOMAIN_ATTEMPTS} ROS domains in a row had nodes of other runs on them; the '
                f'last: {found}'
            )
    output = plant_output(truth_path, scenario)
    if statuses is not None:
        statuses[PLANT_STATUS] = output.status
    return truth_result(scenario, output.truth, mode), wall_s


def _logging(run_dir):
    """
    Return the environment of a run's processes with their ROS log files in the run directory.

    ``RUN_DIR/logs/ros`` (rcl writes a file per process, into ~/.ros/log by default), unless
    ROS_LOG_DIR says where.
    """
    log_dir = os.environ.get('ROS_LOG_DIR', str(run_dir / 'logs' / 'ros'))
    return {**os.environ, 'ROS_LOG_DIR': log_dir}


@contextmanager
def discovery_of(kind, domain_id, log_dir):
    """
    Yield the Discovery of a run on ``domain_id``; with ``kind`` ``server``, its server running.

    The discovery server (platoon_ros.graph.discovery) listens on the domain's port from before the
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
        raise GraphError(str(err)) from None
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
                   foxglove_port, external, timing, progress, say):
    """
    Run ``plan`` on ``monitor``'s domain; the wall time (s).

    Its nodes start at once, while the monitor listens for nodes of other runs: the plant starts
    the run only once the monitor has said that it is ready (the monitor is among its
    ``ready_nodes``), after platoon_ros.graph.monitor.PROBE_S and once it sees every node of the
    plan, so that a leftover of the same name as one of them shows as a second one.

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
    say(header)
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
                watch = showing(watch, monitor.clock, progress, scenario.control_period_s)
            launcher.sample_memory()
            sampled = [time.monotonic()] * 2  # when resident, when proportional

            def step(duration_s):
                watch(duration_s)
                now = time.monotonic()
                if now - sampled[0] >= MEMORY_SAMPLE_S:
                    proportional = now - sampled[1] >= PROPORTIONAL_SAMPLE_S
                    sampled[0] = now
                    sampled[1] = now if proportional else sampled[1]
                    launcher.sample_memory(proportional=proportional)

            status = launcher.wait(plant, timeout_s, poll_s=POLL_S[mode], tolerated=tolerated,
                                   step=step)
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

"""``platoon run SCENARIO``: the scenario through the full ROS graph, one OS process per node.

Builds the node plan (platoon_ros.cli.plan), starts it over real DDS on loopback on a ROS domain of
its own, waits until the graph is connected (the plant has announced its start), waits for the plant
to end the run, stops every process (also on Ctrl-C and on failure) and prints the summary of
``platoon sim``: the same keys computed by the same function (platoon_ros.core.simulator.
result_from_truth) from the plant's ground truth (y, v and the commanded u of every period), each
follower paired with its lane predecessor; a lockstep run gives the numbers of ``platoon sim``.
``--record DIR`` adds a recorder, started first and stopped last: the plant waits for it, so the
bag holds the run from period 0 to its end.
"""
import os
import signal
import sys
import tempfile
import time
from contextlib import nullcontext
from pathlib import Path

import numpy as np
import yaml

from platoon_ros.bag.reader import BagReader
from platoon_ros.cli.common import CliError, format_summary, load, resolve_scenario, write_json
from platoon_ros.cli.launcher import Launcher, RunError
from platoon_ros.cli.plan import node_plan, recorder_spec
from platoon_ros.cli.record import missing_messages
from platoon_ros.cli.ros_env import allocate_domain_id, ros_environment
from platoon_ros.core.lane import periods_in_lane
from platoon_ros.core.metrics import summary
from platoon_ros.core.scenario import read_raw
from platoon_ros.core.simulator import result_from_truth

#: How long the graph may take to connect (s, wall).
CONNECT_TIMEOUT_S = 60.0


def add_parser(subparsers):
    p = subparsers.add_parser('run', help='run a scenario through the ROS graph (one process per node)',
                              description=__doc__)
    p.add_argument('scenario', help='scenario name (config/scenarios) or YAML file')
    p.add_argument('--duration', type=float, metavar='S', help='override the duration (s)')
    p.add_argument('--mode', choices=('lockstep', 'realtime'), default='lockstep',
                   help='lockstep: the plant owns /clock and waits for every control (deterministic, default); '
                        'realtime: wall clock and timers')
    p.add_argument('--composed', action='store_true', help='run every node in one process')
    p.add_argument('--json', metavar='FILE', help='write the summary as JSON')
    p.add_argument('--plots', metavar='DIR', help='write PNG plots like the paper figures')
    p.add_argument('--run-dir', metavar='DIR', help='keep parameter files, logs and the ground truth here')
    p.add_argument('--record', metavar='DIR',
                   help='record the run into the new bag directory DIR (every platoon topic, /clock, /diagnostics)')
    p.add_argument('--timeout', type=float, metavar='S',
                   help='give up if the run has not ended after this long (s, wall); default from the duration')
    p.set_defaults(run=run)
    return p


def _interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def run(args):
    # SIGTERM and SIGHUP end the run like Ctrl-C, so the launcher always stops its processes.
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, _interrupt)
    scenario = load(args.scenario, args.duration)
    run_dir = Path(args.run_dir) if args.run_dir else Path(tempfile.mkdtemp(prefix=f'platoon_{scenario.name}_'))
    if args.record and Path(args.record).exists():
        raise CliError(f'--record {args.record}: already exists; the recorder writes a new bag directory')
    result, wall_s = run_graph(scenario, args.mode, run_dir, composed=args.composed, record=args.record,
                               scenario_text=scenario_yaml(args.scenario, scenario), timeout_s=args.timeout)
    report = summary(scenario, result)
    report['wall_time_s'] = wall_s
    print(format_summary(report))
    print(f'wall time {wall_s:.1f} s, real-time factor {report["duration_s"] / wall_s:.2f}')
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
        in_lane = periods_in_lane(scenario.n_vehicles, scenario.outside, scenario.events, periods) \
            if scenario.has_lane_events else None
        problems = missing_messages(bag, scenario.n_vehicles, periods, args.mode == 'lockstep', in_lane)
        for problem in problems:
            print(f'platoon run: error: the bag is incomplete: {problem}', file=sys.stderr)
        if problems:
            return 1
    return 0


def run_graph(scenario, mode, run_dir, composed=False, record=None, scenario_text='', timeout_s=None):
    """Run ``scenario`` through the ROS graph on a ROS domain of its own; returns the plant's ground
    truth as a SimResult and the wall time (s). What ``platoon run`` and ``platoon compare --ros`` do.

    :param mode: ``lockstep`` or ``realtime``.
    :param run_dir: where the parameter files, logs and ground truth go (created).
    :param composed: every node in one process.
    :param record: a new bag directory to record the run into, or None.
    :param scenario_text: the scenario as YAML, published on /platoon/scenario for the run.
    :param timeout_s: give up after this long (s, wall); default from the duration.
    :raises CliError: the graph did not connect, a node failed, or the run did not end in time.
    """
    run_dir = Path(run_dir)
    truth_path = run_dir / 'ground_truth.npz'
    plan = node_plan(scenario, mode, output_path=truth_path, recorders=1 if record else 0)
    recorder = recorder_spec(record) if record else None
    timeout_s = timeout_s or (scenario.duration_s + 60.0 if mode == 'realtime' else 120.0 + 10.0 * scenario.duration_s)
    domain = os.environ.get('ROS_DOMAIN_ID')
    lease = nullcontext(int(domain)) if domain else allocate_domain_id()
    with lease as held:
        domain_id = held if isinstance(held, int) else held.domain_id
        env = ros_environment(domain_id)
        print(f'{scenario.name}: {len(plan)} nodes, {mode}{" composed" if composed else ""}, '
              f'ROS domain {domain_id}, run dir {run_dir}')
        started = time.monotonic()
        monitor = RunMonitor(env, domain_id, scenario_text)
        try:
            with Launcher(plan, env, run_dir, composed=composed, recorder=recorder) as launcher:
                plant = 'composed' if composed else 'plant'
                monitor.wait_for_start(launcher, plant)
                # In realtime the plant's watchdog brakes a vehicle whose node is gone and the run goes on.
                tolerated = [name for name in launcher.processes if name not in (plant, 'recorder')] \
                    if mode == 'realtime' and not composed else []
                status = launcher.wait(plant, timeout_s, tolerated=tolerated)
                if status != 0:
                    raise RunError(f'the plant exited with status {status}:\n{launcher.log_tail(plant)}')
        except RunError as err:
            raise CliError(f'{err}\n(logs in {run_dir / "logs"})') from None
        finally:
            monitor.close()
        wall_s = time.monotonic() - started
    return load_truth(scenario, truth_path, mode), wall_s


class RunMonitor:
    """The launcher's own node on the run's domain: it announces the scenario and sees the start.

    It publishes the scenario as YAML, latched on /platoon/scenario, for as long as the run lasts
    (a recorder joining at any time records it), and :meth:`wait_for_start` waits for the plant's
    /plant/start_time: the graph is connected.
    """

    def __init__(self, env, domain_id, scenario_yaml):
        os.environ.update({k: env[k] for k in ('AMENT_PREFIX_PATH', 'RMW_IMPLEMENTATION',
                                               'FASTDDS_DEFAULT_PROFILES_FILE', 'FASTRTPS_DEFAULT_PROFILES_FILE',
                                               'ROS_AUTOMATIC_DISCOVERY_RANGE')})
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String

        from platoon_ros.nodes import interfaces as ifc
        self._rclpy, self._ifc = rclpy, ifc
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.SignalHandlerOptions.NO)
        self.node = rclpy.create_node('platoon_run', context=self.context)
        self.node.create_publisher(String, ifc.SCENARIO, ifc.LATCHED_QOS).publish(String(data=scenario_yaml))
        self._started = []
        self.node.create_subscription(ifc.MESSAGE_TYPES[ifc.START_TIME], ifc.START_TIME, self._started.append,
                                      ifc.LATCHED_QOS)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def wait_for_start(self, launcher, plant, timeout_s=CONNECT_TIMEOUT_S):
        """Wait until the plant announces its start (or has already ended the run)."""
        deadline = time.monotonic() + timeout_s
        while not self._started:
            if launcher.processes[plant].poll() == 0:
                return  # the run was over before the announcement reached us (e.g. an early collision)
            launcher.check_alive()
            if time.monotonic() > deadline:
                raise RunError(f'the graph did not connect within {timeout_s:g} s; last lines of {plant}:\n'
                               f'{launcher.log_tail(plant)}')
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)


def scenario_yaml(name_or_path, scenario):
    """The scenario as one YAML document: ``extends`` resolved, the duration override applied."""
    raw = read_raw(resolve_scenario(name_or_path))
    raw.pop('extends', None)
    raw['duration_s'] = scenario.duration_s
    return yaml.safe_dump(raw, sort_keys=False)


def load_truth(scenario, path, mode):
    """The plant's ground truth (.npz: ``t``, ``y``, ``v`` and the commanded ``u`` of every period) as a
    SimResult: :func:`~platoon_ros.core.simulator.result_from_truth`, as ``platoon sim`` and ``platoon
    report`` compute theirs."""
    if not Path(path).is_file():
        raise CliError(f'the plant wrote no ground truth at {path}')
    with np.load(path) as truth:
        return result_from_truth(scenario, truth['t'], truth['y'], truth['v'], truth['u'], mode=f'graph-{mode}')

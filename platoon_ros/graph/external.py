"""
External vehicles: followers whose node is not platoon_ros's (``platoon run --external K``).

The node plan keeps an external follower's NodeSpec (name ``vehicle``, namespace ``/vehicle_<k>``,
the parameters and remappings a built-in vehicle gets) but the launcher does not start it. Instead
:meth:`External.join` writes its parameter file, prints what its node must do (the ROS domain,
the namespace, the topics, a ready command line; docs/controller_contract.md) or starts the
command it was given (``platoon check``, the pytest fixture), and waits until the node has
published its model and said on /platoon/ready that it is ready for the run. From then on the run
is like any other: the plant waits for the node's control of every period in lockstep, and its
watchdog brakes the vehicle in realtime when the node dies or falls silent.

The node learns the run id from its ``run_id`` parameter (in the parameter file) and follows
/platoon/run as every node of the run does (platoon_ros.nodes.membership): it leaves when the run
ends. :meth:`External.finish` checks that it does, within :data:`LEAVE_S` of the end; a node that
is still there then, or has published controls after the run's last period, is a problem of the
run (:attr:`External.problems`, an error of ``platoon run``).
"""
import os
import shlex
import sys
import time

from platoon_ros.core.fields import key, settings
from platoon_ros.core.protocol import Observation
from platoon_ros.core.timing import Timing
from platoon_ros.core.vehicle_model import VehicleConstants
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.launcher import processes_whose_command, RunError, share_niceness
from platoon_ros.graph.plan import node_process_name, replace_law
from platoon_ros.nodes import interfaces as ifc
from platoon_ros.nodes.vehicle import LINK_TOPICS, READING_TOPICS

#: How long ``platoon run`` waits for an external node to be ready, by default (s, wall).
EXTERNAL_TIMEOUT_S = 120.0
#: How long after the run's end an external node may still be on the domain (s, wall): a node of a
#: run leaves within 2 s of its end (platoon_ros.nodes.membership) on a quiet machine; a loaded
#: one (a load average of 40 on 2 cores) took 5 s to deliver the end and tear a node down.
LEAVE_S = 10.0
#: How long a lockstep run goes on after an external node it saw has left the graph (s, wall).
GONE_S = 2.0
#: The environment variables a node needs to join the run's domain on loopback
#: (platoon_ros.graph.ros_env.ros_environment).
ENV_VARIABLES = ('ROS_DOMAIN_ID', 'RMW_IMPLEMENTATION', 'FASTDDS_DEFAULT_PROFILES_FILE',
                 'ROS_AUTOMATIC_DISCOVERY_RANGE')
#: The parameters every external controller needs (the others are the built-in laws'): the run, the
#: position, the time base and the own model (docs/controller_contract.md).
CONTRACT_PARAMETERS = ('run_id', 'index', *(key(f) for f in settings(Timing)),
                       *(key(f) for f in settings(VehicleConstants)))


class External:
    """
    The external vehicles of one run and, for each, the command that starts it (or None).

    :param vehicles: follower index -> the command line of its node (a list, to which the
        ``--ros-args`` of the run are appended, started and stopped with the run), or None: the
        user starts it, from what :meth:`join` prints.
    :param timeout_s: how long to wait for every external node to be ready (s, wall).
    :param plant_parameters: parameters of the plant to override (``platoon check`` shortens
        ``lockstep_timeout_s``).
    :param laws: followers that run another built-in law than their scenario's (follower index ->
        law, platoon_ros.graph.plan.replace_law; the pytest fixture).
    """

    def __init__(self, vehicles, timeout_s=EXTERNAL_TIMEOUT_S, plant_parameters=None, laws=None):
        self.vehicles = dict(vehicles)
        self.timeout_s = float(timeout_s)
        self.plant_parameters = dict(plant_parameters or {})
        self.laws = dict(laws or {})
        #: What the external nodes did wrong at the end of the run, one line each.
        self.problems = []
        self._specs = {}
        self._models = set()
        self._ready = set()
        self._t0_ns = None
        self._last_stamp_ns = None
        self._ended = False
        self._after_end = {}
        self._staying_at_end = ()
        self._run_id = None
        self._period_ns = 0
        self._delay_periods = 0
        self._last_period = 0
        self._seen = {}  # k -> what was seen of it when (:meth:`_observe`)

    @staticmethod
    def parse(text):
        """Parse the follower indices of ``--external K[,K...]``."""
        try:
            indices = [int(part) for part in text.split(',')]
        except ValueError:
            raise ValueError(f'expected K[,K...], vehicle indices, got {text!r}') from None
        if len(set(indices)) != len(indices):
            raise ValueError(f'expected each vehicle once, got {text!r}')
        return indices

    def prepare(self, plan, scenario):
        """
        Apply :attr:`plant_parameters` to the plan's plant and :attr:`laws` to its followers.

        :return: the plan.
        """
        for spec in plan:
            if spec.executable == 'plant':
                spec.parameters.update(self.plant_parameters)
            elif spec.external:  # the node knows the last period: N - 1, N = duration / period
                spec.parameters['duration_s'] = scenario.duration_s
        for k, law in self.laws.items():
            if k in self.vehicles:
                raise GraphError(f'vehicle {k}: either external or replaced by a law, not both')
            replace_law(plan, scenario, k, law)
        return plan

    def join(self, plan, scenario, env, monitor, launcher):
        """
        Bring in every external node and wait until each is ready; return the time waited (s).

        Writes each node's parameter file, prints its instructions or starts its command, and
        spins ``monitor`` (a platoon_ros.graph.monitor.RunMonitor) until every node has published
        its model and said that it is ready.

        :raises RunError: a node not ready within ``timeout_s``, or its command exited first.
        """
        started = time.monotonic()
        self._specs = {int(spec.parameters['index']): spec for spec in plan if spec.external}
        node = monitor.node
        node.create_subscription(ifc.MESSAGE_TYPES[ifc.READY], ifc.READY, self._on_ready,
                                 ifc.READY_QOS)
        period_ns = ifc.seconds_to_ns(scenario.control_period_s)
        last = round(scenario.duration_s / scenario.control_period_s) - 1
        self._period_ns, self._last_period = period_ns, last
        self._delay_periods = scenario.delay_periods
        node.create_subscription(ifc.MESSAGE_TYPES[ifc.START_TIME], ifc.START_TIME,
                                 lambda msg: self._on_start(msg, last * period_ns),
                                 ifc.LATCHED_QOS)
        run_id = self._run_id = monitor.run_id
        for k, spec in sorted(self._specs.items()):
            node.create_subscription(ifc.MESSAGE_TYPES[ifc.MODEL], f'{spec.namespace}/{ifc.MODEL}',
                                     lambda msg, k=k: self._models.add(k), ifc.LATCHED_QOS)
            node.create_subscription(ifc.MESSAGE_TYPES[ifc.CONTROL],
                                     f'{spec.namespace}/{ifc.CONTROL}',
                                     lambda msg, k=k: self._on_control(k, msg), ifc.PERIODIC_QOS)
            self._observe(node, k, spec.namespace)
            params_file = launcher.write_params(spec)
            arguments = spec.ros_arguments(params_file)
            command = self.vehicles.get(k)
            if command is None:
                print(instructions(k, spec, arguments, env, self.timeout_s, run_id), flush=True)
            else:
                launcher.spawn(process_name(k), list(command) + arguments)
        deadline = started + self.timeout_s
        while not self._all_ready(run_id):
            launcher.check_alive()
            if time.monotonic() > deadline:
                raise RunError(self._not_ready(run_id, launcher))
            monitor.watch()
        for k, spec in sorted(self._specs.items()):
            if self.vehicles.get(k) is None:
                self._share_niceness(k, launcher)
        return time.monotonic() - started

    def _share_niceness(self, k, launcher):
        """
        Give the session of vehicle k's node, started by the user, the niceness of the run.

        As the launcher does for the processes it starts
        (platoon_ros.graph.launcher.share_niceness):
        the node is found by its parameter file on its command line.
        """
        params = str(launcher.run_dir / 'params' / f'{node_process_name(self._specs[k])}.yaml')
        for pid in processes_whose_command(lambda args: params in args):
            try:
                if share_niceness(pid):
                    print(f'external vehicle {k}: its session (process {pid}) now runs at the '
                          f'niceness of platoon run, {os.getpriority(os.PRIO_PROCESS, 0)}',
                          flush=True)
            except PermissionError as err:
                print(f'platoon run: warning: external vehicle {k}: cannot give its session the '
                      f'niceness of the run: {err}', file=sys.stderr)

    def _observe(self, node, k, ns):
        """Keep when each input and each control of vehicle k is seen (:meth:`observation`)."""
        seen = self._seen[k] = {'readings': {}, 'controls': [], 'samples': {}, 'watermarks': []}

        def reading(msg):
            seen['readings'][ifc.stamp_ns(msg.header.stamp)] = time.monotonic_ns()

        def sample(msg):
            stamp = ifc.stamp_ns(msg.header.stamp)
            if msg.header.frame_id == ifc.WATERMARK_FRAME:
                seen['watermarks'].append((stamp, time.monotonic_ns()))
            else:
                seen['samples'].setdefault(stamp, time.monotonic_ns())
        for topic, _ in READING_TOPICS.values():
            node.create_subscription(ifc.MESSAGE_TYPES[topic], f'{ns}/{topic}', reading,
                                     ifc.PERIODIC_QOS)
        topic = LINK_TOPICS['predecessor']
        node.create_subscription(ifc.MESSAGE_TYPES[topic], f'{ns}/{topic}', sample,
                                 ifc.PERIODIC_QOS)

    def observation(self, k, outcome=''):
        """
        Return what was seen of external vehicle k (platoon_ros.core.protocol.Observation).

        :param outcome: how the run ended (empty: completed).
        """
        seen = self._seen.get(k, {'readings': {}, 'controls': [], 'samples': {}, 'watermarks': []})
        t0, period = self._t0_ns, self._period_ns
        readings = {(stamp - t0) // period: at for stamp, at in seen['readings'].items()
                    if t0 is not None and stamp >= t0 and (stamp - t0) % period == 0}
        samples = {(stamp - t0) // period: at for stamp, at in seen['samples'].items()
                   if t0 is not None and (stamp - t0) % period == 0}
        spec = self._specs.get(k)
        ready = spec is not None and k in self._models and (spec.fqn, self._run_id) in self._ready
        return Observation(period, self._delay_periods, self._last_period, t0, readings,
                           list(seen['controls']), samples, list(seen['watermarks']), ready,
                           k not in self._staying_at_end, outcome)

    def _on_ready(self, msg):
        self._ready.add((msg.key, msg.value))

    def _on_start(self, msg, last_offset_ns):
        self._t0_ns = ifc.stamp_ns(msg.clock)
        self._last_stamp_ns = self._t0_ns + last_offset_ns

    def _on_control(self, k, msg):
        stamp = ifc.stamp_ns(msg.header.stamp)
        if k in self._seen:
            self._seen[k]['controls'].append((stamp, msg.accel.linear.x, time.monotonic_ns()))
        if self._ended or (self._last_stamp_ns is not None and stamp > self._last_stamp_ns):
            self._after_end.setdefault(k, []).append(stamp)

    def _all_ready(self, run_id):
        return all(k in self._models and (spec.fqn, run_id) in self._ready
                   for k, spec in self._specs.items())

    def _not_ready(self, run_id, launcher):
        lines = []
        for k, spec in sorted(self._specs.items()):
            lacks = [what for what, done in (
                (f'published {spec.namespace}/{ifc.MODEL}', k in self._models),
                (f'said on {ifc.READY} that {spec.fqn} is ready for run {run_id}',
                 (spec.fqn, run_id) in self._ready)) if not done]
            if not lacks:
                continue
            others = sorted(key for key, value in self._ready
                            if key.startswith(spec.namespace + '/') and key != spec.fqn)
            hint = (f' ({", ".join(others)} said it is ready: the node must be named {spec.fqn})'
                    if others else '')
            line = (f'external vehicle {k}: no node has {" nor ".join(lacks)} within '
                    f'{self.timeout_s:g} s (--external-timeout){hint}')
            if self.vehicles.get(k) is not None:
                line += f'; last lines of its command:\n{launcher.log_tail(process_name(k))}'
            lines.append(line)
        return '\n'.join(lines)

    def watch(self, monitor, mode, launcher):
        """
        Return a step for the launcher's wait: the monitor's watch, and a check of the nodes.

        In lockstep the run ends once an external node has left the graph for :data:`GONE_S`
        (the plant cannot step without its control); in realtime the plant's watchdog brakes its
        vehicle and the run goes on.
        """
        gone_since = {}  # k -> since when (s, monotonic) a node seen in the graph is not in it

        def step(poll_s):
            monitor.watch(poll_s)
            if mode != 'lockstep' or launcher.processes[launcher.plant_name].poll() is not None:
                return
            present = set(monitor.node.get_node_names_and_namespaces())
            now = time.monotonic()
            for k, spec in self._specs.items():
                if (spec.name, spec.namespace) in present:
                    gone_since[k] = None
                elif k in gone_since:
                    since = gone_since[k] = gone_since[k] or now
                    if now - since > GONE_S:
                        raise RunError(f'external vehicle {k}: its node {spec.fqn} left the ROS '
                                       'graph before the end of the run; a lockstep run cannot '
                                       'go on without its controls')
        return step

    def finish(self, monitor, launcher):
        """
        Wait up to :data:`LEAVE_S` after the run's end for every external node to leave.

        :attr:`problems` gets the nodes that did not, and those that published controls after the
        run: stamped after its last period, or sent once it ended.
        """
        self._ended = True
        deadline = time.monotonic() + LEAVE_S
        staying = self._staying(monitor, launcher)
        while staying and time.monotonic() < deadline:
            monitor.watch()
            staying = self._staying(monitor, launcher)
        self._staying_at_end = tuple(staying)
        for k in staying:
            self.problems.append(f'external vehicle {k}: its node {self._specs[k].fqn} was still '
                                 f'running {LEAVE_S:g} s after the run ended; a node must leave '
                                 f'when {ifc.RUN} says {ifc.RUN_ENDED} '
                                 '(docs/controller_contract.md)')
        for k, stamps in sorted(self._after_end.items()):
            self.problems.append(f'external vehicle {k}: published {len(stamps)} controls after '
                                 f'the run (stamps {stamps[0]} to {stamps[-1]} ns; the last '
                                 f'period is stamped {self._last_stamp_ns} ns)')

    def _staying(self, monitor, launcher):
        present = set(monitor.node.get_node_names_and_namespaces())
        staying = []
        for k, spec in sorted(self._specs.items()):
            if self.vehicles.get(k) is not None:
                if launcher.processes[process_name(k)].poll() is None:
                    staying.append(k)
            elif (spec.name, spec.namespace) in present:
                staying.append(k)
        return staying


def process_name(k):
    """Name the launcher's process of external vehicle k's command."""
    return f'external_{k}'


def instructions(k, spec, arguments, env, timeout_s, run_id):
    """
    Write what ``platoon run --external`` prints for follower k.

    Where its node must be, what it must use, and a command line that starts it.
    """
    ns = spec.namespace
    subscribes = [f'{ns}/{topic}' for topic, _ in READING_TOPICS.values()]
    subscribes += [f'{ns}/{LINK_TOPICS["predecessor"]}', ifc.START_TIME, ifc.RUN]
    subscribes += [f'{target} (as {source})' for source, target in spec.remappings]
    publishes = [f'{ns}/{ifc.CONTROL}', f'{ns}/{ifc.MODEL}',
                 f'{ifc.READY} (key {spec.fqn}, value {run_id})']
    variables = ' '.join(f'{name}={shlex.quote(env[name])}' for name in ENV_VARIABLES)
    params = arguments[arguments.index('--params-file') + 1]
    return '\n'.join([
        f'external vehicle {k}: start its node now; waiting {timeout_s:g} s for it '
        '(docs/controller_contract.md)',
        f'  ROS domain {env["ROS_DOMAIN_ID"]}, namespace {ns}, node name {spec.name}, '
        f'run {run_id}',
        f'  subscribe to: {", ".join(subscribes)}',
        f'  publish: {", ".join(publishes)}',
        f'  parameters ({", ".join(CONTRACT_PARAMETERS)}, ...): {params}',
        '  command:',
        f'    export {variables}',
        f'    ros2 run YOUR_PACKAGE YOUR_EXECUTABLE {shlex.join(arguments)}',
    ])

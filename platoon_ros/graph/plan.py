"""
Node plan: a scenario turned into the nodes of the graph, each with its executable, name.

Namespace, parameters and remappings. ``platoon run`` starts it (one process per node, or all in
one with ``--composed``); ``launch/platoon.launch.py`` builds the same plan for ROS's launch
system.

The graph for n + 1 vehicles::

    plant (/)  --gap, gap_rate, speed-->  vehicle (/vehicle_k)  --control-->  plant vehicle
    (/vehicle_{k-1}) --control--> delay_relay (/vehicle_k) --predecessor_control--> vehicle
    (/vehicle_k) vehicle (/vehicle_{k-1}) --model (latched)--> vehicle (/vehicle_k) as
    predecessor_model

With ``controller.law: path`` each follower k also hears the leader, through two relays of its own
in /vehicle_k (the same link configuration as the predecessor's, each its own seed)::

    vehicle (/vehicle_0) --control--> leader_control_relay (/vehicle_k) --leader_control--> vehicle
    (/vehicle_k) plant --/vehicle_0/speed--> leader_speed_relay (/vehicle_k) --leader_speed-->
    vehicle (/vehicle_k) vehicle (/vehicle_0) --model (latched)--> vehicle (/vehicle_k) as
    leader_model

Every law keeps the predecessor relay; an acc follower does not listen to it (no communication),
but the link's statistics stay in the run's diagnostics.

``platoon run --record DIR`` adds :func:`recorder_spec`, which the launcher starts before the plan
and stops after it; the plan's plant then waits for the recorder (``recorders``).
"""
from dataclasses import dataclass, field, replace

from platoon_ros.core.attack import to_text
from platoon_ros.core.delay import link_seed
from platoon_ros.core.fields import key, settings
from platoon_ros.core.lane import predecessor_schedules
from platoon_ros.core.leader import PROFILE_FIELDS
from platoon_ros.core.scenario import LEADER_COMMON, PlantSettings
from platoon_ros.core.timing import CLOCK_KEYS, MODES, Timing
from platoon_ros.core.vehicle_model import VehicleConstants
from platoon_ros.graph.errors import GraphError
from platoon_ros.nodes import interfaces as ifc
import yaml

#: Executable name (``ros2 run platoon_ros <name>``) -> Python module with its ``main``.
EXECUTABLES = {
    'plant': 'platoon_ros.nodes.plant',
    'vehicle': 'platoon_ros.nodes.vehicle',
    'delay_relay': 'platoon_ros.nodes.delay_relay',
    'recorder': 'platoon_ros.nodes.recorder',
}

#: How often the recorder of a run looks for new topics (s): the plant waits for it to subscribe.
RECORDER_DISCOVERY_PERIOD_S = 0.1
#: Executables that look at the whole ROS graph, not only at their own topics: the recorder finds
#: every topic, the plant checks that the recorders subscribe to every topic. With a discovery
#: server they are super clients (platoon_ros.graph.discovery).
SUPER_CLIENTS = frozenset({'plant', 'recorder'})


@dataclass
class NodeSpec:
    """
    One node of the plan.

    ``executable`` (a key of EXECUTABLES), node ``name``, ``namespace``, ``parameters`` (name ->
    value) and ``remappings`` (from, to).
    """

    executable: str
    name: str
    namespace: str
    parameters: dict
    remappings: list = field(default_factory=list)
    #: Started by the user, not by the launcher (``--external``, platoon_ros.graph.external).
    external: bool = False

    @property
    def fqn(self):
        """Fully qualified node name."""
        return f"{self.namespace.rstrip('/')}/{self.name}"

    @property
    def module(self):
        return EXECUTABLES[self.executable]

    def ros_arguments(self, params_file):
        """
        Return the ``--ros-args`` part of the node's command line.

        With its parameters in ``params_file``.
        """
        args = ['--ros-args', '-r', f'__node:={self.name}', '-r', f'__ns:={self.namespace}',
                '--params-file', str(params_file)]
        for source, target in self.remappings:
            args += ['-r', f'{source}:={target}']
        return args

    def params_yaml(self):
        """
        Return the node's parameters as a ROS 2 parameter file (``/**: ros__parameters:``).

        Every string is quoted, so that each value keeps its type: rcl's parser reads an unquoted
        ``run_id: 006643240259`` as a double, which a node that declares it a string refuses.
        """
        return yaml.dump({'/**': {'ros__parameters': self.parameters}}, Dumper=_QuotingDumper,
                         sort_keys=True)


class _QuotingDumper(yaml.SafeDumper):
    """A YAML dumper that writes every string single-quoted (ROS parameter files)."""


_QuotingDumper.add_representer(
    str, lambda dumper, text: dumper.represent_scalar('tag:yaml.org,2002:str', text, style="'"))


def node_plan(scenario, mode='lockstep', output_path='', recorders=0, external=(), pace=1.0):
    """
    Return the nodes of a run of ``scenario`` in time ``mode`` (``lockstep`` or ``realtime``).

    :param pace: simulated seconds per wall second of a realtime run (platoon_ros.core.pacing),
        given to every node that keeps time.
    :param output_path: the new bag directory the plant writes its record of the run into; empty
        for nowhere.
    :param recorders: recorder nodes (:func:`recorder_spec`) that must subscribe to every platoon
        topic before the plant starts the run.
    :param external: followers whose vehicle node the user starts (their NodeSpecs are marked
        ``external``; the plant waits for them like for any vehicle).
    """
    if mode not in MODES:
        raise ValueError(f'mode: expected one of {MODES}, got {mode!r}')
    pace = Timing(mode, scenario.control_period_s, scenario.theta_s, scenario.history,
                  pace).pace
    n = scenario.n_vehicles
    for k in external:
        if not 1 <= k < n:
            raise GraphError(f'--external {k}: expected a follower, 1..{n - 1} in {scenario.name}')
    if external and scenario.has_lane_events:
        raise GraphError(f'--external: {scenario.name} has lane events; an external vehicle '
                         'follows one predecessor for the whole run')
    path = scenario.controller.law == 'path'
    leader_ns = ifc.vehicle_namespace(0)
    plant = NodeSpec('plant', 'plant', '/',
                     _plant_parameters(scenario, mode, output_path, 0, recorders))
    plan = [plant]
    schedules = {}
    if scenario.has_lane_events:
        if mode != 'lockstep':
            raise GraphError(
                f'{scenario.name}: events: lane events run in lockstep only (the schedules are in '
                f'periods of sim time), got --mode {mode}')
        schedules = {k: [int(x) for pair in schedule for x in pair] for k, schedule in
                     predecessor_schedules(n, scenario.outside, scenario.events).items()}
        plant.parameters.update({
            'initial_positions_m': _floats(scenario.initial_positions_m()),
            'lane_events': [x for e in scenario.events for x in (e.period, e.vehicle, e.behind)]})
        if scenario.outside:
            plant.parameters['outside'] = [int(k) for k in scenario.outside]
    for k in range(n):
        ns = ifc.vehicle_namespace(k)
        remappings = [] if k == 0 else [(ifc.PREDECESSOR_MODEL,
                                         f'{ifc.vehicle_namespace(k - 1)}/{ifc.MODEL}')]
        if k > 0 and path:
            remappings.append((ifc.LEADER_MODEL, f'{leader_ns}/{ifc.MODEL}'))
        plan.append(NodeSpec('vehicle', 'vehicle', ns, _vehicle_parameters(scenario, mode, k),
                             remappings, external=k in external))
        if k == 0:
            continue
        if schedules:
            plan[-1].parameters['predecessor_schedule'] = schedules[k]
        links = [('delay_relay', 'predecessor', f'{ifc.vehicle_namespace(k - 1)}/{ifc.CONTROL}',
                  ifc.PREDECESSOR_CONTROL)]
        if path:
            links += [('leader_control_relay', 'leader_control', f'{leader_ns}/{ifc.CONTROL}',
                       ifc.LEADER_CONTROL),
                      ('leader_speed_relay', 'leader_speed', f'{leader_ns}/{ifc.SPEED}',
                       ifc.LEADER_SPEED)]
        for name, link, source, output in links:
            plan.append(
                NodeSpec('delay_relay', name, ns, _relay_parameters(scenario, mode, k, link),
                         [('input', source), ('output', f'{ns}/{output}')]))
            if schedules and link == 'predecessor':
                plan[-1].parameters['input_schedule'] = schedules[k]
    if mode == 'lockstep':  # the plant waits until every relay hears /clock
        plant.parameters['clock_subscribers'] = sum(spec.executable == 'delay_relay'
                                                    for spec in plan)
    # ... and, in both modes, until every vehicle and relay has said it is ready
    # (nodes/membership.py).
    plant.parameters['ready_nodes'] = [spec.fqn for spec in plan if spec is not plant]
    for spec in plan:
        spec.parameters['pace'] = float(pace)
    return plan


#: The laws a follower of a run may be given instead of its scenario's (:func:`replace_law`): those
#: that need no link beyond the predecessor's.
REPLACEMENT_LAWS = ('paper', 'acc', 'ploeg')


def replace_law(plan, scenario, k, law):
    """
    Give follower k of ``plan`` the built-in ``law`` instead of its scenario's.

    With the gains of the scenario's ``controller`` section.
    """
    if law not in REPLACEMENT_LAWS:
        raise GraphError(f'vehicle {k}: law {law!r}: expected one of {REPLACEMENT_LAWS}')
    if scenario.controller.law == 'path':
        raise GraphError(
            f'vehicle {k}: {scenario.name} runs path; a replaced law needs its relays')
    spec = next((spec for spec in plan if spec.executable == 'vehicle'
                 and spec.parameters['index'] == k and k > 0), None)
    if spec is None:
        raise GraphError(f'vehicle {k}: expected a follower, 1..{scenario.n_vehicles - 1}')
    spec.parameters.update(_law_parameters(scenario, law))


def node_process_name(spec):
    """
    Return the name of the process of one node run on its own.

    Its fully qualified name, dotted.
    """
    return spec.fqn.strip('/').replace('/', '.')


def container_plans(plan, count):
    """
    Return the plan in ``count`` containers (lists of NodeSpecs, none empty).

    The nodes of one namespace (vehicle_k with its relays; the plant in /) stay together, in plan
    order, the namespaces split into runs of about equal node count: a vehicle and the relay that
    feeds it in one process.

    :raises ValueError: ``count`` below 1 or above the plan's namespaces.
    """
    units = {}
    for spec in plan:
        units.setdefault(spec.namespace, []).append(spec)
    units = list(units.values())
    if not 1 <= count <= len(units):
        raise ValueError(
            f'containers: expected 1..{len(units)} for a plan of {len(units)} namespaces, '
            f'got {count}'
        )
    containers, filled, j = [[] for _ in range(count)], 0, 0
    for i, unit in enumerate(units):
        # A unit goes to the container whose share (1 / count of the nodes) it starts in,
        # leaving at least one unit for every later container and skipping none.
        share = max(int(filled * count / len(plan)), count - (len(units) - i))
        j = min(share, j + 1) if i else 0
        containers[j].extend(unit)
        filled += len(unit)
    return containers


def container_names(containers):
    """``(process name, specs)`` of each container: ``composed`` for one, else ``container_i``."""
    if len(containers) == 1:
        return [('composed', containers[0])]
    return [(f'container_{i}', specs) for i, specs in enumerate(containers)]


def recorder_spec(output_dir, mode, pace=1.0):
    """
    Return the recorder of a run in ``mode``, into the new bag directory ``output_dir``.

    It records the default selection (every platoon topic, /clock, /diagnostics); in lockstep with
    ``use_sim_time``, so that log times are the plant's sim time (as ``ros2 bag record
    --use-sim-time``), in realtime on receive times (wall clock; at ``pace`` < 1 the run's
    simulated time).
    """
    return NodeSpec('recorder', 'recorder', '/', {
        'output_dir': str(output_dir),
        'discovery_period_s': RECORDER_DISCOVERY_PERIOD_S,
        'use_sim_time': mode == 'lockstep',
        'pace': float(pace),
    })


def _timing(sc, mode):
    """Return the Timing of a run of scenario ``sc`` in ``mode``."""
    return Timing(mode, sc.control_period_s, sc.theta_s, sc.history)


def _floats(values):
    return [float(x) for x in values]


def _plant_parameters(sc, mode, output_path, clock_subscribers, recorders):
    return {
        'vehicle_count': sc.n_vehicles,
        **_settings_parameters(_timing(sc, mode), keys=CLOCK_KEYS),
        'duration_s': sc.duration_s,
        'gamma': _floats(sc.model.gamma),
        'drag': _floats(sc.model.drag),
        'initial_gaps_m': _floats(sc.initial_gaps_m),
        'initial_speeds_mps': _floats(sc.initial_speeds_mps),
        # The Scenario holds PlantSettings' values as its fields of the same names.
        **{
            key(spec): getattr(sc, spec.name)
            for spec in settings(PlantSettings)
        },
        **_settings_parameters(sc.limits),
        **_settings_parameters(sc.sensors),
        'output_path': str(output_path),
        'clock_subscribers': clock_subscribers,
        'recorders': recorders,
    }


def _settings_parameters(settings_instance, prefix='', keys=None):
    """
    Return the node parameters ``<prefix><key>`` of a core settings dataclass instance.

    The node parameters ``<prefix><key>`` of a core settings dataclass instance
    (platoon_ros.nodes.parameters.declare_settings declares them): a windows setting flat, left out
    when empty (an empty list has no type in the YAML); ``keys``: only those.
    """
    params = {}
    for spec in settings(type(settings_instance)):
        if keys is not None and key(spec) not in keys:
            continue
        value = getattr(settings_instance, spec.name)
        if spec.metadata.get('windows'):
            value = [float(t) for window in value for t in window]
            if not value:
                continue
        params[prefix + key(spec)] = value
    return params


def _vehicle_parameters(sc, mode, k):
    params = {
        'index': k,
        **_settings_parameters(_timing(sc, mode)),
        **_settings_parameters(VehicleConstants(float(sc.model.gamma[k]), float(sc.model.drag[k])))
    }
    if k == 0:
        leader = sc.leader
        params.update(
            _settings_parameters(leader, 'leader.',
                                 LEADER_COMMON | set(PROFILE_FIELDS[leader.kind])))
        return params
    params.update(_settings_parameters(replace(sc.gains, beta=float(sc.gains.beta[k - 1]))))
    params.update(_settings_parameters(sc.terms))
    # The scenario was validated against Theorem 1 already.
    params.update(_settings_parameters(replace(sc.options, allow_beta_below_alpha=True)))
    params.update(_law_parameters(sc, sc.controller.law))
    return params


def _law_parameters(sc, law):
    """
    Return a follower's parameters that choose its ``law``.

    With the gains of the scenario's section.
    """
    params = {'controller': law}
    if law != 'paper':
        params.update(_settings_parameters(getattr(sc.controller, law), f'{law}.'))
        params['leader_initial_speed_mps'] = float(sc.initial_speeds_mps[0])
    return params


#: Per link of follower k: its status name on /diagnostics, what its seed adds to the predecessor
#: link's ``seed * 1000 + k``, and the message type it carries.
_RELAY_LINKS = {
    'predecessor': ('link_{j}_{k}', 0, 'geometry_msgs/msg/AccelStamped'),
    'leader_control': ('leader_control_0_{k}', 1 << 29, 'geometry_msgs/msg/AccelStamped'),
    'leader_speed': ('leader_speed_0_{k}', 1 << 30, 'geometry_msgs/msg/TwistStamped'),
}


def _relay_parameters(sc, mode, k, link='predecessor'):
    links = sc.links
    name, seed_offset, message_type = _RELAY_LINKS[link]
    params = {
        **_settings_parameters(_timing(sc, mode), keys=CLOCK_KEYS), 'link_name': name.format(
            j=k - 1, k=k),
        'theta_s': sc.theta_s,
        'seed': (link_seed(sc.seed, k) + seed_offset) % (1 << 31),
        **_settings_parameters(links)
    }
    if link != 'predecessor':
        params['message_type'] = message_type
    elif any(attack.link == k for attack in sc.attacks):
        params['attacks'] = to_text(attack for attack in sc.attacks if attack.link == k)
    return params

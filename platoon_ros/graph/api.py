"""
:func:`run`: a scenario through the ROS graph from Python, the entry point of the library.

What ``platoon run``, the pytest fixture and ``platoon compare --ros`` call::

    from platoon_ros import graph
    result = graph.run('paper_delay', duration_s=2.0)
    print(result.summary['min_gap_m'], result.traces['gaps_m'].shape)
"""
from pathlib import Path

from platoon_ros.bag.reader import BagReader
from platoon_ros.core.health import PLANT_STATUS, run_health
from platoon_ros.core.metrics import summary
from platoon_ros.core.pacing import pace_verdict
from platoon_ros.core.scenario import Scenario
from platoon_ros.core.simulator import SimResult
from platoon_ros.core.timing import MODES
from platoon_ros.graph.completeness import bag_problems
from platoon_ros.graph.diagnostics import refused_messages
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.external import External
from platoon_ros.graph.pace import choose_pace, pace_value
from platoon_ros.graph.recorded import bag_residuals
from platoon_ros.graph.result import RunResult
from platoon_ros.graph.run_dir import run_directory
from platoon_ros.graph.runner import run_graph
from platoon_ros.graph.scenarios import load, scenario_yaml

#: The names of ``layout``, as containers (platoon_ros.graph.layout): a process per node, one.
LAYOUTS = {'per-node': 0, 'composed': 1}


def run(scenario, mode='lockstep', layout=None, record=None, external=None, run_dir=None,
        keep=False, duration_s=None, scenario_text=None, timeout_s=None, foxglove_port=None,
        discovery='auto', progress=None, say=None, pace='auto', force_pace=False):
    """
    Run ``scenario`` through the ROS graph and return its :class:`~.result.RunResult`.

    Every process the run starts is stopped before it returns, also when it raises.

    :param scenario: a scenario name (config/scenarios), a YAML file, or a core Scenario (then
        ``scenario_text``, its YAML, is published for the run; needed with ``record``).
    :param mode: ``lockstep`` (the plant waits for every control: the numbers of ``platoon sim``)
        or ``realtime``.
    :param layout: ``per-node`` (a process per node), ``composed`` (one process), N (an int: the
        nodes in N containers, 0 a process per node) or None (by the plan's size,
        platoon_ros.graph.layout.default_containers).
    :param record: a new bag directory to record the run into, or None.
    :param external: the followers whose vehicle nodes the user starts: a
        platoon_ros.graph.external.External, or a mapping follower index -> the command (a list)
        that starts its node, or None (a node the user starts by hand); None: none.
    :param run_dir: where the run's files go (kept); None: a temporary directory, removed at the
        end unless ``keep`` (kept, and said on stderr, if the run fails once its nodes started).
    :param duration_s: override the scenario's duration (s; a name or file only).
    :param timeout_s: give up if the run has not ended after this long (s, wall); None: from the
        duration.
    :param foxglove_port: serve the live graph to Foxglove on this port of 127.0.0.1; None: not.
    :param discovery: ``auto``, ``simple`` or ``server`` (platoon_ros.graph.discovery.choose).
    :param progress: a progress bar with tqdm's interface to move to the plant's period, or None.
    :param say: prints the run's stdout lines (None: ``print``).
    :param pace: realtime: simulated seconds per wall second, 0 < pace <= 1, or ``auto``: the
        pace a short calibration of this plan (lockstep, then realtime warm-ups that check it;
        platoon_ros.graph.pace) says the machine holds; an explicit pace is refused above the
        lockstep's pace or if its warm-up did not hold. Lockstep: ``auto`` only.
    :param force_pace: run at the explicit ``pace`` without the calibration. Whether the run kept
        its pace is the result's ``pace`` verdict either way (INVALID if it slipped).
    :raises GraphError: bad input (naming the parameter), or the run did not complete: the graph
        did not connect, a node failed, a foreign node took part, the run did not end in time, or
        no pace held in the calibration, or an explicit one did not, without ``force_pace``.
    :raises ScenarioError: the scenario is not valid (naming the field).
    """
    if mode not in MODES:
        raise GraphError(f'mode: expected one of {", ".join(MODES)}, got {mode!r}')
    containers = _containers(layout)
    pace = pace_value(pace)
    if mode != 'realtime' and (force_pace or pace != 'auto'):
        raise GraphError(f'pace: expected a realtime run (mode realtime), got mode {mode}')
    if isinstance(scenario, Scenario):
        if duration_s is not None:
            raise GraphError('duration_s: give it with a scenario name or file, not a Scenario '
                             '(Scenario.with_duration)')
        if record is not None and not scenario_text:
            raise GraphError('scenario_text: expected the scenario as YAML when a Scenario is '
                             'recorded (the bag holds it)')
        text = scenario_text or ''
    else:
        name = scenario
        scenario = load(name, duration_s, option='duration_s')
        text = scenario_text or scenario_yaml(name, scenario)
    if record is not None and Path(record).exists():
        raise GraphError(
            f'record {record}: already exists; the recorder writes a new bag directory')
    if external is not None and not isinstance(external, External):
        external = External(dict(external))
    statuses, timing, detections = {}, {}, {}
    run_pace, calibrated = 1.0, None
    with run_directory(run_dir, scenario.name, keep) as directory:
        if mode == 'realtime':
            run_pace, calibrated = choose_pace(pace, force_pace, scenario, containers,
                                               directory.path, say=say or print)
        result, wall_s = run_graph(scenario, mode, directory.path, containers=containers,
                                   record=record, scenario_text=text, timeout_s=timeout_s,
                                   statuses=statuses, progress=progress,
                                   foxglove_port=foxglove_port, external=external,
                                   discovery=discovery, timing=timing, say=say, pace=run_pace,
                                   detections=detections)
        directory.failed = False
        kept = directory.path if run_dir or keep else None
    verdict = pace_verdict(statuses, scenario.control_period_s, calibrated)
    if verdict is not None:
        timing['tick_wall_s'] = float(statuses[PLANT_STATUS]['tick_wall_s'])
    if scenario.options.detector:  # as the offline simulator gives them (core.network)
        result.extra['detections'] = [detections.get(f'platoon/vehicle_{k}', [])
                                      for k in range(1, scenario.n_vehicles)]
    problems = []
    if record is not None:
        bag = BagReader(record)
        problems = bag_problems(bag, scenario, mode, len(result.t) - 1)
        if mode == 'lockstep' and scenario.options.detector and not problems:
            residuals, _, problem = bag_residuals(bag, scenario, len(result.t))
            if problem is None:  # the check's trace of every period (its residual plot)
                result.extra['residuals'] = residuals
            else:
                problems.append(f'no residual trace: {problem}')
    return RunResult(
        summary=summary(scenario, result),
        traces={name: getattr(result, name) for name in SimResult.SERIES},
        health=run_health(statuses, scenario.n_vehicles) if mode == 'realtime' else None,
        timing=timing, wall_s=wall_s, bag=None if record is None else Path(record),
        run_dir=kept, bag_problems=problems,
        external_problems=list(external.problems) if external else [], sim_result=result,
        pace=verdict, refused=refused_messages(statuses))


def _containers(layout):
    """Return ``layout`` (:func:`run`'s) as containers: 0, N or None."""
    if layout is None or (isinstance(layout, int) and not isinstance(layout, bool)
                          and layout >= 0):
        return layout
    if layout in LAYOUTS:
        return LAYOUTS[layout]
    raise GraphError(f'layout: expected per-node, composed, an integer >= 0 (containers) or None, '
                     f'got {layout!r}')

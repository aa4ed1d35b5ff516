"""Scenarios by name or path: the package's scenario directories, a scenario loaded for a run."""
from pathlib import Path

from platoon_ros.core.scenario import load_scenario, read_raw
from platoon_ros.core.timing import duration_problem
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.ros_env import config_dirs
import yaml


def scenario_dirs():
    """
    Return the directories of the package's scenarios: the source tree's, the installed share's.

    They are searched for scenario names, and for the scenario a file ``extends`` when none of
    that name is next to it.
    """
    return [directory / 'scenarios' for directory in config_dirs()]


def resolve_scenario(name_or_path):
    """Path of a scenario given as a file path or as a name under config/scenarios/."""
    path = Path(name_or_path)
    if path.suffix in ('.yaml', '.yml') or path.exists():
        if not path.is_file():
            raise GraphError(f'scenario file not found: {path}')
        return path
    for directory in scenario_dirs():
        candidate = directory / f'{name_or_path}.yaml'
        if candidate.is_file():
            return candidate
    known = sorted({p.stem for d in scenario_dirs() if d.is_dir() for p in d.glob('*.yaml')})
    raise GraphError(f'unknown scenario {name_or_path!r}: expected a YAML file or one of {known}')


def load(name_or_path, duration_s=None, option='--duration'):
    """
    Load a scenario by name or path, with an optional duration override (s, ``--duration``).

    :param option: what the caller calls the duration, in the error (``duration_s`` from Python).
    :raises GraphError: naming ``option`` if the scenario refuses the duration (core's rule,
        platoon_ros.core.timing.duration_problem).
    """
    scenario = load_scenario(resolve_scenario(name_or_path), scenario_dirs())
    if duration_s is not None:
        problem = duration_problem(duration_s, scenario.control_period_s)
        if problem is not None:
            raise GraphError(f'{option} {duration_s:g}: {problem}')
        scenario = scenario.with_duration(duration_s)
    return scenario


def scenario_yaml(name_or_path, scenario):
    """
    Return the scenario as one YAML document.

    ``extends`` resolved, the duration override applied.
    """
    raw = read_raw(resolve_scenario(name_or_path), scenario_dirs())
    raw.pop('extends', None)
    raw['duration_s'] = scenario.duration_s
    return yaml.safe_dump(raw, sort_keys=False)

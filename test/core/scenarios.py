"""Scenario builders for the core tests: the shipped scenarios with overrides."""
from pathlib import Path

from platoon_ros.core.scenario import read_raw, scenario_from_dict

SCENARIO_DIR = Path(__file__).resolve().parents[2] / 'config' / 'scenarios'
#: Scenarios of a user's own, outside config/scenarios, that README.md runs.
EXAMPLE_DIR = Path(__file__).resolve().parents[2] / 'examples'


def shipped(name, **overrides):
    """Return a shipped scenario with overrides: ``section__key=value`` or ``key=value``."""
    raw = read_raw(SCENARIO_DIR / f'{name}.yaml')
    for key, value in overrides.items():
        section, _, field = key.partition('__')
        if field:
            raw.setdefault(section, {})[field] = value
        else:
            raw[section] = value
    return scenario_from_dict(raw, source=name)

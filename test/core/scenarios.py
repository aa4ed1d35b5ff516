"""Scenario builders for the core tests: the shipped scenarios with overrides."""
from pathlib import Path

from platoon_ros.core.scenario import read_raw, scenario_from_dict
import pytest

SCENARIO_DIR = Path(__file__).resolve().parents[2] / 'config' / 'scenarios'
#: Scenarios of a user's own, outside config/scenarios, that README.md runs.
EXAMPLE_DIR = Path(__file__).resolve().parents[2] / 'examples'
#: The scenarios a test of every shipped scenario takes in ``make test``: the compensated delay and
#: a heterogeneous string. The others take the same path with other parameters (``make
#: test-extended``); no delay and faulty links have lockstep tests of their own in ``make test``
#: (test/cli/test_run_graph.py, test/cli/test_run_faults.py).
MAIN_TIER = ('paper_delay', 'paper_heterogeneous')


def tiered(names):
    """Return pytest params of ``names``: those outside MAIN_TIER marked ``extended``."""
    return [name if name in MAIN_TIER else pytest.param(name, marks=pytest.mark.extended)
            for name in names]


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

"""
The saturation report of a vehicle that saturated and then left the lane.

The plant node and the offline simulator step the same core World (platoon_ros.core.world), so
``platoon run`` (lockstep, over DDS) and ``platoon sim`` report the same vehicles.
"""
import json
import shutil
import sys
from test.cli.test_run_graph import plant_record
from test.core.scenarios import SCENARIO_DIR

import numpy as np
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.simulator import simulate_sampled
import pytest
import yaml

pytestmark = pytest.mark.slow

PLATOON = [sys.executable, '-m', 'platoon_ros.cli.main']
RUN_TIMEOUT_S = 240.0
LEAVER = 3


def leaver_saturates(directory):
    """
    paper_leave for 2 s.

    Vehicle 3 starts 3 m behind vehicle 2, brakes into the -10 m/s^2 limit in its first periods,
    and leaves the lane at 1 s.
    """
    for source in SCENARIO_DIR.glob('*.yaml'):
        shutil.copy(source, directory)
    path = directory / 'leave_saturated.yaml'
    path.write_text(
        yaml.safe_dump({
            'extends': 'paper_leave',
            'name': 'leave_saturated',
            'duration_s': 2.0,
            'events': [{
                'at_s': 1.0,
                'leave': LEAVER
            }],
            'vehicles': {
                'initial_gap_m': [11.0, 11.0, 3.0, 11.0, 11.0]
            },
            'limits': {
                'u_min_mps2': -10.0
            }
        }))
    return path


def test_a_vehicle_that_saturated_and_left_is_reported_alike_offline_and_in_the_graph(
        process_group, tmp_path):
    path = leaver_saturates(tmp_path)
    scenario = load_scenario(path)
    offline = simulate_sampled(scenario)
    clipped = offline.u[:-1, LEAVER] < scenario.limits.u_min_mps2
    leave_period = scenario.events[0].period
    assert clipped[:leave_period].any(
    ) and not clipped[leave_period:].any(), 'the scenario saturates the leaver early'

    sim = process_group.start(
        'sim', PLATOON +
        ['sim', str(path), '--json', str(tmp_path / 'sim.json')])
    run = process_group.start(
        'run', PLATOON + [
            'run',
            str(path), '--run-dir',
            str(tmp_path / 'run'), '--json',
            str(tmp_path / 'run.json')
        ])
    assert sim.wait(120) == 0, sim.output_tail(20)
    assert run.wait(RUN_TIMEOUT_S) == 0, run.output_tail(40)
    sim_report = json.loads((tmp_path / 'sim.json').read_text())
    run_report = json.loads((tmp_path / 'run.json').read_text())
    assert LEAVER in sim_report['saturated']
    assert run_report['saturated'] == sim_report['saturated']
    record = plant_record(tmp_path / 'run', path)
    assert record.status['saturated'] == str(np.flatnonzero(offline.saturated).tolist())
    assert np.array_equal(record.truth.u[:-1],
                          offline.u[:-1]), 'the graph is the offline run bit for bit'

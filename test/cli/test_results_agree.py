"""
Every shipped scenario that runs in lockstep, through the ROS graph.

``platoon run`` prints the summary of ``platoon sim`` key for key, and ``platoon report`` of the
run's bag gives it again (one computation, platoon_ros.core.simulator.result_from_truth, from the
same ground truth).

The scenarios are discovered from config/scenarios. Each run is short (a second of sim time, or
until half a second after its last lane event) and composed (every node in one process: the same
node classes as one process per node), recorded, on the test's own ROS domain.
"""
import json
import sys
from test.cli.summaries import differences
from test.core.scenarios import MAIN_TIER, SCENARIO_DIR, tiered

from platoon_ros.cli.main import main
from platoon_ros.core.scenario import load_scenario
import pytest
import yaml

pytestmark = pytest.mark.slow

PLATOON = [sys.executable, '-m', 'platoon_ros.cli.main']
RUN_TIMEOUT_S = 240.0
#: Sim time of a run without lane events, and after the last lane event (s).
SHORT_S, AFTER_EVENT_S = 1.0, 0.5
#: Every shipped scenario: the graph runs each in lockstep (``platoon run --mode lockstep``, the
#: default).
SCENARIOS = sorted(path.stem for path in SCENARIO_DIR.glob('*.yaml'))
# make test runs test.core.scenarios.MAIN_TIER of them, make test-extended the others; a lane event
# through the graph is test_run_lane's.


def short_duration_s(name):
    """Return a duration that covers the scenario's lane events (s)."""
    events = load_scenario(SCENARIO_DIR / f'{name}.yaml').events
    return max([SHORT_S] + [event.at_s + AFTER_EVENT_S for event in events])


def test_paper_merge_and_paper_leave_are_covered_past_their_events():
    assert {'paper_merge', 'paper_leave'} <= set(SCENARIOS)
    assert short_duration_s('paper_merge') > load_scenario(SCENARIO_DIR /
                                                           'paper_merge.yaml').events[0].at_s


def test_the_main_tier_names_shipped_scenarios():
    assert set(MAIN_TIER) <= set(SCENARIOS)


@pytest.mark.parametrize('name', tiered(SCENARIOS))
def test_run_and_report_give_the_summary_of_sim(process_group, tmp_path, capsys, name):
    duration = str(short_duration_s(name))
    assert main(['sim', name, '--duration', duration, '--json', str(tmp_path / 'sim.json')]) == 0
    bag = tmp_path / 'bag'
    child = process_group.start(
        'run', PLATOON + [
            'run', name, '--duration', duration, '--composed', '--run-dir',
            str(tmp_path / 'run'), '--record',
            str(bag), '--json',
            str(tmp_path / 'run.json')
        ])
    status = child.wait(RUN_TIMEOUT_S)
    assert (tmp_path / 'run.json').is_file(), f'exit status {status}\n{child.output_tail(40)}'
    sim, run = (json.loads((tmp_path / f'{what}.json').read_text()) for what in ('sim', 'run'))
    assert (sim['mode'], run['mode']) == ('sampled', 'graph-lockstep'), child.output_tail(40)
    assert differences(sim, run) == [], 'platoon run differs from platoon sim'
    printed = capsys.readouterr().out
    assert sim_lines(printed) in child.stdout(), 'platoon run prints the lines of platoon sim'
    assert status == 0, child.output_tail(40)
    assert main(['report', str(bag), '--json', str(tmp_path / 'report.json')]) == 0
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['mode'] == 'graph-lockstep' and differences(sim, report) == [], \
        'platoon report differs from platoon sim'
    assert report['complete'] and report['warnings'] == []
    assert sim_lines(capsys.readouterr().out) == sim_lines(
        printed), 'platoon report prints the lines of platoon sim'


def sim_lines(out):
    """
    Return the summary lines ``platoon sim`` printed (the first block of ``out``).

    Without the line that names the runner.
    """
    lines = out.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith('scenario ')) + 1
    end = next(i
               for i in range(start, len(lines)) if lines[i].startswith('saturated vehicles')) + 1
    return '\n'.join(lines[start:end])


def test_a_vehicle_that_saturated_and_then_left_is_saturated_in_sim_and_run(
        process_group, tmp_path):
    """
    Vehicle 3's command tops the 100 m/s^2 limit in its first periods, then it leaves at 1 s.

    Saturation is of the periods a vehicle drove in the lane, whichever runner logged them.
    """
    scenario = tmp_path / 'leave_saturated.yaml'
    for source in SCENARIO_DIR.glob('*.yaml'):
        (tmp_path / source.name).write_text(source.read_text())
    scenario.write_text(
        yaml.safe_dump({
            'extends': 'paper_leave',
            'name': 'leave_saturated',
            'duration_s': 2.0,
            'events': [{
                'at_s': 1.0,
                'leave': 3
            }],
            'limits': {
                'u_min_mps2': -1000.0,
                'u_max_mps2': 100.0
            }
        }))
    assert main(['sim', str(scenario), '--json', str(tmp_path / 'sim.json')]) == 0
    child = process_group.start(
        'run', PLATOON + [
            'run',
            str(scenario), '--composed', '--run-dir',
            str(tmp_path / 'run'), '--json',
            str(tmp_path / 'run.json')
        ])
    assert child.wait(RUN_TIMEOUT_S) == 0, child.output_tail(40)
    sim, run = (json.loads((tmp_path / f'{what}.json').read_text()) for what in ('sim', 'run'))
    assert 3 in sim['saturated'] and differences(sim, run) == []
    assert 'saturated vehicles   [3, 4, 5]' in child.stdout()

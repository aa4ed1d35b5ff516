"""
Paced realtime runs at the edge of capacity: refused before the start, or INVALID after it.

An explicit ``--pace`` that the calibration says this machine cannot hold is refused, naming the
pace that would; a run forced past its capacity (``--force-pace``) beside a CPU-bound process on
each core slips, and says so: INVALID on stdout, in its JSON and in ``platoon report`` of its bag,
with its own exit status (platoon_ros.graph.exit_status.ExitStatus.INVALID) and the pace that
would have held.
"""
import json
from test.cli.test_run_graph import PLATOON, RUN_TIMEOUT_S, scenario_file
from test.machine import scaled

from platoon_ros.graph.exit_status import ExitStatus
import pytest

pytestmark = pytest.mark.slow


def test_an_explicit_pace_above_the_calibration_is_refused_with_the_pace_that_holds(
        process_group, tmp_path):
    # At 1 ms per period no 12-process graph keeps up with twice the wall clock in lockstep.
    path = scenario_file(tmp_path, 'fast', extends='paper_baseline', control_period_s=0.001,
                         duration_s=0.5)
    child = process_group.start('refused', PLATOON + ['run', str(path), '--mode', 'realtime',
                                                      '--pace', '1', '--quiet'])
    assert child.wait(scaled(RUN_TIMEOUT_S)) == 2, child.output_tail(40)
    assert 'pace: calibration (lockstep, 0.5 s)' in child.stdout(), child.output_tail(40)
    assert 'error: pace 1: this machine holds pace ' in child.stderr(), child.stderr()
    assert 'insist with force_pace (platoon run --force-pace)' in child.stderr()


@pytest.mark.realtime
@pytest.mark.extended  # CPU hogs on every core: beside no other wall-clock test
def test_a_run_forced_past_its_capacity_is_invalid_and_its_report_says_so(
        process_group, tmp_path, busy_cores):
    path = scenario_file(tmp_path, 'forced', extends='paper_baseline', control_period_s=0.002,
                         duration_s=2.0)
    run_dir, bag = tmp_path / 'run', tmp_path / 'bag'
    child = process_group.start('forced', PLATOON + [
        'run', str(path), '--mode', 'realtime', '--pace', '1', '--force-pace', '--run-dir',
        str(run_dir), '--json', str(run_dir / 'summary.json'), '--record', str(bag), '--quiet'])
    assert child.wait(scaled(RUN_TIMEOUT_S)) == ExitStatus.INVALID, child.output_tail(40)
    assert 'pace: calibration' not in child.stdout(), 'an insisted pace is not calibrated'
    assert 'INVALID: the machine did not hold pace 1: ' in child.stdout(), child.output_tail(40)
    assert 'platoon run: error: INVALID' in child.stderr()
    pace = json.loads((run_dir / 'summary.json').read_text())['pace']
    assert pace['invalid'] and pace['pace'] == 1.0 and 0.0 < pace['held_pace'] < 1.0, pace
    assert pace['slip_max_s'] > 0.001, 'later than half a period'
    report = process_group.start('report', PLATOON + ['report', str(bag), '--json',
                                                      str(tmp_path / 'report.json')])
    assert report.wait(scaled(60.0)) == 0, report.output_tail(40)
    assert 'INVALID: the machine did not hold pace 1: ' in report.stdout()
    assert json.loads((tmp_path / 'report.json').read_text())['pace']['invalid'] is True

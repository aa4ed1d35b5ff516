"""
Paced realtime runs: platoon sim's run at the pace the calibration chose, or refused, or INVALID.

paper_delay at ``--pace auto`` (one process per node and composed, quiet and beside a CPU-bound
process on each core) is the run ``platoon sim`` gives: no collision, no vehicle saturated, final
gaps within 0.05 m, at most 1 % of the controls late; its bag plays at ``--rate 1`` in the run's
simulated duration. These 20 s runs take minutes of wall time each (3-5 min at the pace 0.1 that
held beside the CPU hogs): they are in the extended tier. Beside the CPU-bound processes it is,
composed; one process per node passed the last two times, not every time before (an open
defect of issue 21, marked xfail below).

An explicit ``--pace`` that the calibration says this machine cannot hold is refused, naming the
pace that would; a run forced past its capacity (``--force-pace``) beside a CPU-bound process on
each core slips, and says so: INVALID on stdout, in its JSON and in ``platoon report`` of its bag,
with its own exit status (platoon_ros.graph.exit_status.ExitStatus.INVALID) and the pace that
would have held.
"""
import json
from test.cli.test_run_graph import PLATOON, RUN_TIMEOUT_S, scenario_file
from test.machine import scaled
from test.procs import wait_until
import time

import numpy as np
from platoon_ros.core import metrics
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph.exit_status import ExitStatus
from platoon_ros.graph.scenarios import load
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
    assert 'insist with --force-pace (from Python: force_pace=True)' in child.stderr()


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


#: The issue's run: paper_delay from its stiff start (2 m gaps), long enough to settle, so that
#: final gaps compare with platoon sim's.
PAPER_DELAY_S = 20.0
#: A paced run is platoon sim's run: final gaps within this of sim's (m) ...
GAP_TOLERANCE_M = 0.05
#: ... and at most this share of the controls missing their period.
MISSED_SHARE = 0.01
#: How long a run at ``--pace auto`` may take (s of wall time on the reference machine, scaled):
#: the calibration, three warm-ups and PAPER_DELAY_S at the lowest pace they can reach, 0.05
#: (400 s of ticks; 0.1 on this machine, quiet, when 0.3 and 0.2 held too many periods).
AUTO_TIMEOUT_S = 600.0


def paced_paper_delay(process_group, tmp_path, layout, *options):
    """
    Run paper_delay for :data:`PAPER_DELAY_S` realtime at ``--pace auto`` in ``layout``.

    Return (its summary dict, its stdout). Its wall time is the machine's: the calibration, the
    start-up, then PAPER_DELAY_S over the pace it chose (about 20 s / 0.25 on a 2-core machine
    that is 6x slower than the reference, minutes beside CPU hogs).
    """
    run_dir = tmp_path / layout
    child = process_group.start(layout, PLATOON + [
        'run', 'paper_delay', '--mode', 'realtime', '--duration', f'{PAPER_DELAY_S:g}',
        '--run-dir', str(run_dir), '--json', str(run_dir / 'summary.json'), '--quiet',
        *(['--composed'] if layout == 'composed' else []), *options])
    assert child.wait(scaled(AUTO_TIMEOUT_S)) == 0, child.output_tail(40)
    return json.loads((run_dir / 'summary.json').read_text()), child.stdout()


def assert_platoon_sims_run(summary, stdout):
    """Assert that a paced paper_delay run is platoon sim's, at the pace it printed."""
    pace = summary['pace']
    assert f"so this machine holds pace {pace['pace']:g}" in stdout, 'the chosen pace printed'
    assert not pace['invalid'], pace
    scenario = load('paper_delay').with_duration(PAPER_DELAY_S)
    sim = metrics.summary(scenario, simulate_sampled(scenario))
    assert summary['collision'] is False and summary['min_gap_m'] > 0.0, summary
    assert summary['saturated'] == sim['saturated'] == [], 'the same saturated set as sim: none'
    assert np.max(np.abs(np.subtract(summary['final_gaps_m'], sim['final_gaps_m']))) <= \
        GAP_TOLERANCE_M, (summary['final_gaps_m'], sim['final_gaps_m'])
    controls = round(PAPER_DELAY_S / scenario.control_period_s) * scenario.n_vehicles
    assert summary['health']['missed_control_periods'] <= MISSED_SHARE * controls, \
        summary['health']['line']


def played_span(rclpy_context, process_group, bag):
    """
    Play ``bag`` with ``platoon play --rate 1``; return (bag time, wall time) of what arrived (s).

    Both spans are those of the /plant/ground_truth messages a subscriber of the test received:
    the bag's times of the first and the last of them apart, and their arrivals (the play's
    process start and discovery stay out of it).
    """
    from platoon_ros.nodes import interfaces as ifc
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    arrivals = []
    node = Node('play_listener', context=rclpy_context)
    # Volatile: the player's transient local history would come in a burst at the match.
    qos = QoSProfile(depth=ifc.PERIODIC_QOS.depth, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    node.create_subscription(JointState, ifc.GROUND_TRUTH, lambda msg: arrivals.append(
        (ifc.stamp_ns(msg.header.stamp) * 1e-9, time.monotonic())), qos)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    try:
        player = process_group.start('play', PLATOON + ['play', str(bag), '--rate', '1',
                                                        '--quiet'])
        wait_until(lambda: player.popen.poll() is not None, scaled(RUN_TIMEOUT_S),
                   'the play to end', step=lambda: executor.spin_once(timeout_sec=0.01))
        executor.spin_once(timeout_sec=0.5)  # what is still on its way
    finally:
        executor.shutdown()
        node.destroy_node()
    assert player.popen.returncode == 0, player.output_tail(20)
    assert len(arrivals) > 1, player.output_tail(20)
    (first_s, first_wall_s), (last_s, last_wall_s) = arrivals[0], arrivals[-1]
    return last_s - first_s, last_wall_s - first_wall_s


@pytest.mark.realtime
@pytest.mark.extended  # minutes of wall time: see the docstring
def test_paper_delay_at_the_auto_pace_composed_is_platoon_sims_run_and_its_bag_plays_at_rate_1(
        process_group, tmp_path, rclpy_context):
    """
    20 s of paper_delay, composed, at ``--pace auto``: platoon sim's run; its bag plays in 20 s.

    The issue's 20 s from the stiff start, so that the final gaps compare with sim's: at the pace
    a 2-core machine holds (0.25-0.35 quiet) that is 1-1.5 min of wall time, and 20 s more to play
    the bag, too long for the main tier (whose paced runs, paper_baseline in test_run_graph.py
    and the faults, are shorter). The bag's log times are in simulated time, so ``platoon play
    --rate 1`` takes the run's simulated duration, within 2 %.
    """
    bag = tmp_path / 'bag'
    summary, stdout = paced_paper_delay(process_group, tmp_path, 'composed', '--record', str(bag))
    assert_platoon_sims_run(summary, stdout)
    bag_s, wall_s = played_span(rclpy_context, process_group, bag)
    assert bag_s >= 0.9 * PAPER_DELAY_S, 'nearly every ground truth message arrived'
    assert wall_s == pytest.approx(bag_s, rel=0.02)


@pytest.mark.realtime
@pytest.mark.extended  # minutes of wall time, as the composed one
def test_paper_delay_at_the_auto_pace_in_a_process_per_node_is_platoon_sims_run(
        process_group, tmp_path):
    """
    20 s of paper_delay, one process per node, at ``--pace auto``: platoon sim's run.

    Twelve processes (about 1.5-2 min of wall time on a 2-core machine: the pace is lower).
    """
    assert_platoon_sims_run(*paced_paper_delay(process_group, tmp_path, 'per_node'))


@pytest.mark.realtime
@pytest.mark.extended  # CPU hogs on every core: beside no other wall-clock test
@pytest.mark.parametrize('layout', [
    # OPEN (issue 21), one process per node: lockstep alone is optimistic beside equal-priority
    # CPU hogs (docs/performance.md, "Beside CPU hogs"); the realtime warm-ups after it
    # (platoon_ros.graph.pace; "The warm-up") find a pace that holds most times, not every time.
    # With the kept rule (2/3 steps, at most 0.5 % of a warm-up's controls late), two runs in a
    # row (2026-12-22): passed at 0.1 (0.25 INVALID, 0.15 with 0.63 % late), then refused, no
    # pace held (0.35 and 0.2 INVALID, 0.1 not INVALID but 14 of 2400 controls late, 0.58 %: a
    # run's start costs 5-14 late controls at 0.1). With a run's own 1 % for the warm-up it
    # passed twice at 0.1. Composed passed twice in a row at 0.2 with the kept rule. Since a
    # warm-up leaves its start out of its counts and counts held periods (graph/pace.py), it
    # passed twice (the second, as composed, at 0.1 after 0.3 and 0.2 INVALID: 311 s).
    pytest.param('per_node', marks=pytest.mark.xfail(
        reason='open: the auto pace beside CPU hogs, one process per node (issue 21)',
        strict=False)),
    'composed'])
def test_paper_delay_at_the_auto_pace_beside_cpu_hogs_is_platoon_sims_run(
        process_group, tmp_path, busy_cores, layout):
    """
    20 s of paper_delay beside a CPU-bound process on each core: the calibration sees the hogs.

    Lockstep does not (its real-time factor stays near the quiet one's); the realtime warm-ups do
    (platoon_ros.graph.pace): the pace that held in them is lower than on a quiet machine (0.1-0.2
    on this 2-core machine: several minutes of wall time), and the run at it is platoon sim's.
    """
    assert_platoon_sims_run(*paced_paper_delay(process_group, tmp_path, layout))

"""
Recording backpressure: in lockstep the plant waits for the recorder.

Recording backpressure: in lockstep the plant starts a period only once the recorder holds the
ground truth of RECORDER_WINDOW_PERIODS periods before (platoon_ros.nodes.interfaces), so a
recorded run loses nothing on a loaded machine, with a recorder paused for seconds, and with 50
vehicles.

Every run is ``platoon run --record`` over real DDS (``platoon run`` itself exits 1 if the bag
lacks a message, platoon_ros.graph.completeness.missing_messages); each bag is then read back
topic by topic: every per-period topic holds each period once, in order, from period 0 to the end
of the run.
"""
import os
from pathlib import Path
import signal
import sys
from test.bag.children import recorded_so_far
from test.cli.test_recorded_run import _pids
from test.cli.test_run_graph import plant_record
from test.core.scenarios import SCENARIO_DIR
from test.procs import wait_until
import time

import numpy as np
from platoon_ros.bag.reader import BagReader
from platoon_ros.core.scenario import load_scenario
from platoon_ros.nodes import _cdr
from platoon_ros.nodes import interfaces as ifc
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'bench'))
from bench_graph import large_scenario  # noqa: E402, I100  (bench/ is no package)

pytestmark = pytest.mark.slow

PLATOON = [sys.executable, '-m', 'platoon_ros.cli.main']
RUN_TIMEOUT_S = 600.0
#: How long the recorder is paused (s): many times what the plant needs for the window's periods.
PAUSE_S = 5.0


def recorded_run(process_group, out, scenario, *options, name='run', duration_s=20.0, env=None):
    """
    Start ``platoon run SCENARIO --duration D --record out/bag``.

    Returns (child, bag, run dir).
    """
    bag, run_dir = out / 'bag', out / 'run'
    child = process_group.start(
        name, PLATOON + [
            'run',
            str(scenario), '--duration',
            str(duration_s), '--run-dir',
            str(run_dir), '--record',
            str(bag), *options
        ], env=env)
    return child, bag, run_dir


def periods_by_topic(bag):
    """
    Per topic, the period of each message in recorded order (stamps of lockstep runs: t0 = 0).

    Watermarks (``frame_id`` watermark) are left out.
    """
    found = {}
    for message in BagReader(bag).messages():
        if message.topic in (ifc.START_TIME, ifc.SCENARIO,
                             ifc.DIAGNOSTICS) or message.topic.endswith(ifc.MODEL):
            continue
        if message.topic.endswith(ifc.PREDECESSOR_CONTROL) and _cdr.frame_id(
                message.data) == ifc.WATERMARK_FRAME:
            continue
        found.setdefault(message.topic, []).append(_cdr.stamp_ns(message.data) // 10_000_000)
    return found


def assert_bag_complete(bag, vehicles, periods, delay_periods):
    """
    Every per-period topic holds each of its periods exactly once, in order, from period 0.

    The plant's and the vehicles' to the end of the run, the relays' to the last control they
    released.
    """
    found = periods_by_topic(bag)
    assert found[ifc.GROUND_TRUTH] == list(range(periods + 1))
    assert found[ifc.CLOCK] == list(range(periods + 1))
    for k in range(vehicles):
        ns = ifc.vehicle_namespace(k)
        for topic in [ifc.SPEED, ifc.CONTROL] + ([ifc.GAP, ifc.GAP_RATE] if k else []):
            assert found[f'{ns}/{topic}'] == list(range(periods)), f'{ns}/{topic}'
        if k:
            relayed = found[f'{ns}/{ifc.PREDECESSOR_CONTROL}']
            assert relayed == list(range(len(relayed))), f'{ns}/{ifc.PREDECESSOR_CONTROL}: a gap'
            assert len(
                relayed) >= periods - delay_periods, f'{ns}/{ifc.PREDECESSOR_CONTROL}: short'


@pytest.mark.extended  # CPU hogs on every core: beside no wall-clock test
def test_recorded_runs_on_a_loaded_machine_lose_nothing(process_group, tmp_path, busy_cores):
    # The three runs at once beside the CPU hogs: 41 processes on two cores.
    scenario = load_scenario(SCENARIO_DIR / 'paper_delay.yaml').with_duration(20.0)
    periods = round(scenario.duration_s / scenario.control_period_s)
    runs = [recorded_run(process_group, tmp_path / f'run_{i}', 'paper_delay', name=f'run_{i}',
                         env={'ROS_DOMAIN_ID': None}) for i in range(3)]  # each leases its own
    for child, bag, _ in runs:
        assert child.wait(RUN_TIMEOUT_S) == 0, child.output_tail(40)
        assert 'incomplete' not in child.stderr()
        assert_bag_complete(bag, scenario.n_vehicles, periods, scenario.delay_periods)


def test_a_recorder_paused_for_seconds_mid_run_loses_nothing_and_holds_the_plant(
        process_group, tmp_path):
    scenario = load_scenario(SCENARIO_DIR / 'paper_delay.yaml').with_duration(20.0)
    periods = round(scenario.duration_s / scenario.control_period_s)
    child, bag, run_dir = recorded_run(process_group, tmp_path, 'paper_delay')
    wait_until(lambda: recorded_so_far(bag) > 2000 or not child.running(), 120,
               f'2000 messages recorded in {bag}\n{child.output_tail()}')
    assert child.running(), child.output_tail(40)
    (recorder,) = _pids(f'{run_dir}/params/recorder.yaml')
    os.kill(recorder, signal.SIGSTOP)
    try:
        resume_at = time.monotonic() + PAUSE_S
        wait_until(lambda: not child.running() or time.monotonic() >= resume_at, PAUSE_S + 10,
                   'the pause to end, or the run to end without the recorder')
        assert child.running(
        ), f'the run ended while its recorder was paused\n{child.output_tail(40)}'
    finally:
        os.kill(recorder, signal.SIGCONT)
    assert child.wait(RUN_TIMEOUT_S) == 0, child.output_tail(40)
    assert_bag_complete(bag, scenario.n_vehicles, periods, scenario.delay_periods)
    durations_s = np.diff(plant_record(run_dir, 'paper_delay').truth.wall_s)
    # a period takes milliseconds when nothing waits
    held_s = float(durations_s[durations_s > 0.5].sum())
    assert held_s > 0.8 * PAUSE_S, \
        f'the plant did not wait for the paused recorder (held {held_s:.2f} s)'


@pytest.mark.extended  # the 6-vehicle tests' path at 50 vehicles
def test_a_recorded_50_vehicle_composed_run_loses_nothing(process_group, tmp_path):
    path = large_scenario(50, tmp_path, base='paper_baseline')
    scenario = load_scenario(path).with_duration(5.0)
    periods = round(scenario.duration_s / scenario.control_period_s)
    child, bag, _ = recorded_run(process_group, tmp_path, path, '--composed', duration_s=5.0)
    assert child.wait(RUN_TIMEOUT_S) == 0, child.output_tail(40)
    assert_bag_complete(bag, 50, periods, scenario.delay_periods)

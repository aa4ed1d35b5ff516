"""
The speed of the machine the suite runs on, measured once per test process.

Wall-clock waits of the tests (a node's join, a rejoin, an external node taking part) are given for
the reference machine of docs/performance.md; :func:`slowness` says how much slower this one is
right now (a short timing probe of the offline simulator, bench/bench_sim.py's 6-vehicle case,
against its microseconds per period there), and :func:`scaled` stretches a wait by it. A wait only
bounds a condition (test.procs.wait_until): on a fast machine the test is no slower.
:func:`graph_pace` is the pace a realtime run of the graph holds here, for tests that must choose
their run's length or waits before it starts.
"""
import functools
import shutil
import statistics
import subprocess
import sys
import tempfile
from test.core.scenarios import SCENARIO_DIR
import time

from platoon_ros.core.scenario import read_raw, scenario_from_dict
from platoon_ros.core.simulator import simulate_sampled

#: bench_sim.py's 6 vehicles at 1 ms on the reference day (us per period; docs/performance.md).
REFERENCE_US_PER_PERIOD = 51.8
#: Periods of one probe (1 ms each), and how many probes (the median counts).
PROBE_PERIODS, PROBES = 1000, 3


@functools.cache
def slowness():
    """Return this machine's slowness against the reference (>= 1; 1: as fast or faster)."""
    raw = read_raw(SCENARIO_DIR / 'paper_baseline.yaml')  # bench_sim.py's scaled_baseline(6)
    raw['vehicles'].update(initial_gap_m='equilibrium')
    raw.update(control_period_s=0.001, duration_s=PROBE_PERIODS * 0.001)
    scenario = scenario_from_dict(raw, source='slowness_probe')
    times = []
    for _ in range(PROBES):
        start = time.perf_counter()
        simulate_sampled(scenario, record_every=PROBE_PERIODS)
        times.append(time.perf_counter() - start)
    us_per_period = 1e6 * statistics.median(times) / PROBE_PERIODS
    return max(1.0, us_per_period / REFERENCE_US_PER_PERIOD)


def scaled(timeout_s):
    """Return the wall-clock wait ``timeout_s`` (s, on the reference machine) on this machine."""
    return timeout_s * slowness()


@functools.cache
def graph_pace():
    """
    Return the pace (simulated s per wall s) this machine holds for a realtime paper_baseline run.

    One process per node, measured once per test process by the first step of ``platoon run
    --pace auto``'s calibration (platoon_ros.graph.pace: a short lockstep run, the pace its margin
    gives), for a test that must know its pace before it starts the run (its duration or its waits
    depend on it). Not its realtime warm-ups: beside the other pytest worker they refused every
    pace at times (a fresh clone's make test: lockstep real-time factor 0.51, warm-ups at 0.25,
    0.15 and 0.1 did not hold), and they cost 20-60 s each. A paced test's run that slipped is
    INVALID and says so (test.cli.test_run_graph.unless_invalid repeats it once).

    A calibration whose run monitor's DDS teardown hung holding the interpreter lock
    (platoon_ros.nodes.shutdown: faulthandler ends the process, its stacks on stderr, before it
    could print what it measured; seen once in a fresh clone's make test, in rclpy's
    ``destroy_publisher``) is measured again, once.
    """
    for attempt in range(2):
        # In a process of its own: the test process stays out of DDS (a run's teardown in-process
        # can hang), and the calibration is stopped if it does not end in time. Its run directory
        # is removed here, also when the process was ended before it could.
        run_dir = tempfile.mkdtemp(prefix='platoon_test_pace_')
        try:
            result = subprocess.run([sys.executable, '-c', _CALIBRATION, run_dir],
                                    capture_output=True, text=True,
                                    timeout=scaled(CALIBRATION_TIMEOUT_S), check=False)
        finally:
            shutil.rmtree(run_dir, ignore_errors=True)
        if result.returncode == 0 or not _teardown_hung(result.stderr):
            break
    assert result.returncode == 0, f'the pace calibration failed:\n{result.stderr[-2000:]}'
    return float(result.stdout.split()[-1])


def _teardown_hung(stderr):
    """Whether a process was ended by platoon_ros.nodes.shutdown's hard exit (its stacks)."""
    return 'Timeout (' in stderr and 'platoon_ros/nodes/shutdown.py' in stderr


#: How long the calibration may take on the reference machine (s, wall).
CALIBRATION_TIMEOUT_S = 60.0
_CALIBRATION = f"""
from pathlib import Path
import sys
from platoon_ros.core.scenario import load_scenario
from platoon_ros.graph.pace import calibrate, pace_of_rate
print(pace_of_rate(calibrate(load_scenario({str(SCENARIO_DIR / 'paper_baseline.yaml')!r}), 0,
                             Path(sys.argv[1]))))
"""

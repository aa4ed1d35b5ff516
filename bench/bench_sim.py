"""
Offline simulator speed.

Prints a table of sampled-data periods per second for 6, 100 and 1000 vehicles (1 ms control
period), the wall time of 100 vehicles x 100 s at 1 ms (goal: under 5 s), and of a 20 000 s
paper_baseline run in the continuous mode (goal: under 30 s).

The strings are paper_baseline's vehicles scaled to n, started at the equilibrium gap so that no
vehicle saturates (a long string started from 2 m gaps drives its rear to the actuator limits,
NOTES.md). Run: ``make bench`` or ``python bench/bench_sim.py [--quick]``.
"""
import argparse
from pathlib import Path
import time

from platoon_ros.core.scenario import read_raw, scenario_from_dict
from platoon_ros.core.simulator import simulate_continuous, simulate_sampled

BASELINE = Path(__file__).resolve().parents[1] / 'config' / 'scenarios' / 'paper_baseline.yaml'


def scaled_baseline(vehicles, period_s, duration_s):
    raw = read_raw(BASELINE)
    raw['vehicles'].update(count=vehicles, initial_gap_m='equilibrium')
    raw.update(control_period_s=period_s, duration_s=duration_s)
    return scenario_from_dict(raw, source=f'baseline_x{vehicles}')


def timed(function):
    start = time.perf_counter()
    result = function()
    return result, time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--quick', action='store_true',
                        help='shorter runs (a smoke test of the script)')
    args = parser.parse_args()
    scale = 0.1 if args.quick else 1.0
    print(f"{'case':<44} {'periods/s':>12} {'us/period':>10} {'wall (s)':>9} {'goal':>8}")
    for vehicles, duration in ((6, 20.0), (100, 100.0), (1000, 10.0)):
        scenario = scaled_baseline(vehicles, 0.001, duration * scale)
        periods = round(scenario.duration_s / scenario.control_period_s)
        result, wall = timed(lambda: simulate_sampled(scenario, record_every=1000))
        assert not result.collision and not result.saturated.any()
        goal = '< 5 s' if vehicles == 100 and not args.quick else ''
        print(
            f'{f"sampled, {vehicles} vehicles x {scenario.duration_s:g} s at 1 ms":<44} '
            f'{periods / wall:12.0f} '
            f'{1e6 * wall / periods:10.1f} {wall:9.2f} {goal:>8}')
    long_run = read_raw(BASELINE)
    long_run['duration_s'] = 20000.0 * scale
    scenario = scenario_from_dict(long_run, source='paper_baseline_20000s')
    result, wall = timed(lambda: simulate_continuous(scenario, sample_period_s=1.0))
    assert not result.collision
    print(
        f'{f"continuous, paper_baseline {scenario.duration_s:g} s":<44} {"":>12} {"":>10} '
        f'{wall:9.2f} '
        f'{"< 30 s" if not args.quick else "":>8}')


if __name__ == '__main__':
    main()

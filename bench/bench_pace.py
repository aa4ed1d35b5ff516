"""
bench_pace: the highest pace a realtime run holds on this machine, beside the lockstep rate.

For paper_delay (10 ms period) with 6 and 20 vehicles (``--sizes``), one process per node and
composed, it measures the lockstep real-time factor F after start-up (platoon_ros.graph.pace's
calibration, ``--calibration`` s of simulated time), then runs realtime (platoon_ros.graph.runner's
run_graph) from ``--pace-from`` (default: platoon_ros.graph.pace.pace_of_rate(F), the pace
``--pace auto`` tries first) in steps of ``--step``: up while it holds, or, if that first pace did
not hold, down until one holds (or none down to one step did). It prints the highest that held:
not INVALID (platoon_ros.core.pacing), at most 1 % of the controls missing their period, final gaps
within 0.05 m of ``platoon sim``, and what the pace one step above it said. The table's ``/ F``
column is that pace over F (goal: at least 0.5). The machine's speed (bench_sim.py's microseconds
per period for 6 vehicles at 1 ms) heads the table, so that tables of different days compare.
Nothing is asserted: this only prints. (bench_graph and bench_sim are imported from this file's
directory.)

Usage::

    python bench/bench_pace.py [--sizes 6 20] [--duration 10] [--calibration 2] [--step 0.05]
"""
import argparse
from pathlib import Path
import tempfile
import time

from bench_graph import large_scenario
from bench_sim import scaled_baseline, timed
import numpy as np
from platoon_ros.core.health import run_health
from platoon_ros.core.pacing import pace_verdict
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph import GraphError
from platoon_ros.graph.pace import calibrate, CALIBRATION_S, pace_of_rate, PACE_STEP
from platoon_ros.graph.runner import run_graph
from platoon_ros.graph.scenarios import load

#: A pace holds with at most this share of controls missing their period ...
LATE_SHARE = 0.01
#: ... and final gaps within this of platoon sim's (m).
GAP_TOLERANCE_M = 0.05


def attempt(scenario, containers, pace, sim_gaps):
    """Return ``(held, why)`` of one realtime run of ``scenario`` at ``pace``."""
    statuses = {}
    with tempfile.TemporaryDirectory(prefix='platoon_bench_pace_') as run_dir:
        try:
            result, _ = run_graph(scenario, 'realtime', run_dir, containers=containers,
                                  statuses=statuses, pace=pace)
        except GraphError as err:
            return False, f'failed: {str(err).splitlines()[0]}'
    verdict = pace_verdict(statuses, scenario.control_period_s)
    periods = len(result.t) - 1
    late = sum(run_health(statuses, scenario.n_vehicles).missed.values())  # as graph.pace counts
    late_share = late / (periods * scenario.n_vehicles)
    gaps = result.y[-1, :-1] - result.y[-1, 1:]
    gap_error = float(np.max(np.abs(gaps - sim_gaps)))
    why = (f'slipped max {verdict.slip_max_s * 1e3:.1f} ms, ticks {verdict.tick_rtf:.3f}, late '
           f'{late_share:.2%}, gaps {gap_error:.3f} m')
    held = (not verdict.invalid and late_share <= LATE_SHARE and gap_error <= GAP_TOLERANCE_M
            and not result.collision)
    return held, ('INVALID, ' if verdict.invalid else '') + why


def tried(scenario, containers, pace, sim_gaps):
    """Return :func:`attempt` at ``pace``, said on stdout."""
    ok, why = attempt(scenario, containers, round(pace, 4), sim_gaps)
    print(f'    pace {pace:.2f}: {"holds" if ok else "does not hold"} ({why})', flush=True)
    return ok, f'{pace:.2f}: {why}'


def highest_held(scenario, containers, start, step, sim_gaps):
    """
    Return ``(pace, note)``: the highest pace that held (module docstring; None: none did).

    ``note`` is what the pace one step above it said ('' at pace 1).
    """
    ok, note = tried(scenario, containers, start, sim_gaps)
    if not ok:
        pace = start - step
        while pace >= step - 1e-9:
            ok, why = tried(scenario, containers, pace, sim_gaps)
            if ok:
                return pace, note
            pace, note = pace - step, why
        return None, note
    held, pace = start, start + step
    while pace <= 1.0 + 1e-9:
        ok, why = tried(scenario, containers, pace, sim_gaps)
        if not ok:
            return held, why
        held, pace = pace, pace + step
    return held, ''


def row(scenario, containers, args, work):
    """Print one row: F, the highest pace that held, what the pace above it said."""
    factor = calibrate(scenario.with_duration(args.calibration), containers, Path(work))
    sim = simulate_sampled(scenario)
    sim_gaps = sim.y[-1, :-1] - sim.y[-1, 1:]
    held, note = highest_held(scenario, containers, args.pace_from or pace_of_rate(factor),
                              args.step, sim_gaps)
    layout = 'composed' if containers else 'one process per node'
    ratio = '' if held is None else f'{held / factor:.2f}'
    print(f'{scenario.n_vehicles:>8} {layout:<22} {factor:9.2f} '
          f'{"none" if held is None else f"{held:.2f}":>9} {ratio:>8}   {note}', flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--sizes', type=int, nargs='+', default=[6, 20])
    parser.add_argument('--duration', type=float, default=10.0, help='realtime runs (s)')
    parser.add_argument('--calibration', type=float, default=CALIBRATION_S,
                        help='lockstep calibration (s of simulated time)')
    parser.add_argument('--step', type=float, default=PACE_STEP)
    parser.add_argument('--pace-from', type=float, help="first pace (default: --pace auto's)")
    args = parser.parse_args(argv)
    probe = scaled_baseline(6, 0.001, 1.0)
    _, wall_s = timed(lambda: simulate_sampled(probe, record_every=1000))
    print(f'machine: {1e6 * wall_s / 1000:.0f} us per period (bench_sim, 6 vehicles at 1 ms), '
          f'{time.strftime("%Y-%m-%d %H:%M")}')
    print(f'{"vehicles":>8} {"processes":<22} {"lockstep":>9} {"held pace":>9} {"/ F":>8}   '
          'the pace above it')
    with tempfile.TemporaryDirectory(prefix='platoon_bench_pace_') as work:
        for count in args.sizes:
            scenario = (load('paper_delay') if count == 6 else
                        load(str(large_scenario(count, work))))
            scenario = scenario.with_duration(args.duration)
            for containers in (0, 1):
                row(scenario, containers, args, work)


if __name__ == '__main__':
    main()

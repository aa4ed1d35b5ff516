"""
bench_scale: start-up, real-time factor and resident memory of large platoons in lockstep.

For paper_baseline with theta 0.2 s on every link (a scenario that extends it with
``vehicles.count``, in a temporary directory) and each vehicle count of ``--vehicles``, runs
``platoon run`` (a process per run, its ``--json`` read back) one process per node
(``--per-node``), ``--composed`` and ``--containers 2``, and prints one row each:

- start-up: wall time from the launch of the first process to period 0 (the plant's start), s;
- the real-time factor from period 0 to the end of the run (simulated time / wall time);
- memory: the median peak resident set (VmHWM, shared libraries counted in each process) and the
  median proportional set (Pss, shared pages divided among the processes that map them) of the
  vehicle node processes (one process per node) or of the containers, and the run's total Pss,
  MiB;
- which discovery the run used (simple or the discovery server);
- whether the run's final gaps equal those of ``platoon sim`` of the same scenario bit for bit
  (``platoon_ros.core.simulator.simulate_sampled``, compared as the float64 values of the two
  summaries): every layout computes the same lockstep run.

The machine's load average (``os.getloadavg``) is printed beside each row: on a shared machine
the numbers move with it. Nothing is asserted: this only prints (docs/performance.md).

Usage::

    python bench/bench_scale.py [--vehicles 6 14 20 50] [--layouts per-node composed containers2]
                                [--duration 5]
"""

import argparse
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile

import numpy as np
from platoon_ros.core.metrics import summary
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph.ros_env import config_path
import yaml

#: Layout name -> its options of ``platoon run``.
LAYOUTS = {
    'per-node': ['--per-node'],
    'composed': ['--composed'],
    'containers2': ['--containers', '2'],
}
#: How long one run may take (s, wall).
RUN_TIMEOUT_S = 900.0


def scenario(work, vehicles, duration_s):
    """
    paper_baseline with ``vehicles`` vehicles and theta 0.2 s, written into ``work``.

    Its path.
    """
    shutil.copy(config_path('scenarios', 'paper_baseline.yaml'), work / 'paper_baseline.yaml')
    path = work / f'scale_{vehicles}.yaml'
    path.write_text(
        yaml.safe_dump(
            {
                'extends': 'paper_baseline',
                'name': f'scale_{vehicles}',
                'theta_s': 0.2,
                'duration_s': duration_s,
                'vehicles': {'count': vehicles},
            }
        )
    )
    return path


def row(work, vehicles, layout, duration_s):
    """
    One ``platoon run`` (a process of its own, as a user starts it).

    The table's columns, or its error.
    """
    run_dir = work / f'run_{vehicles}_{layout}'
    summary_path = work / f'summary_{vehicles}_{layout}.json'
    path = scenario(work, vehicles, duration_s)
    command = [
        sys.executable,
        '-m',
        'platoon_ros.cli.main',
        'run',
        str(path),
        *LAYOUTS[layout],
        '--run-dir',
        str(run_dir),
        '--json',
        str(summary_path),
    ]
    try:
        done = subprocess.run(command, capture_output=True, text=True, timeout=RUN_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return {'error': f'no end within {RUN_TIMEOUT_S:g} s'}
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)
    if done.returncode != 0:
        return {'error': (done.stderr.strip().splitlines() or ['?'])[0][:120]}
    report = json.loads(summary_path.read_text())
    timing = report['timing']
    rss, pss = timing['resident_mib'], timing['proportional_mib']
    names = [name for name in rss if name.endswith('.vehicle')] or list(rss)
    return {
        'startup_s': timing['startup_s'],
        'rtf': duration_s / timing['run_wall_s'],
        'rss_mib': float(np.median([rss[name] for name in names])),
        'pss_mib': float(np.median([pss[name] for name in names if name in pss])),
        'total_mib': sum(pss.values()),
        'processes': timing['processes'],
        'discovery': timing['discovery'],
        'final_gaps_m': report['final_gaps_m'],
    }


def sim_final_gaps(path):
    """Return the final gaps (m) of ``platoon sim`` of the scenario file ``path``."""
    scenario = load_scenario(path)
    return summary(scenario, simulate_sampled(scenario))['final_gaps_m']


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument('--vehicles', type=int, nargs='+', default=[6, 14, 20, 50])
    parser.add_argument('--layouts', nargs='+', choices=sorted(LAYOUTS), default=list(LAYOUTS))
    parser.add_argument(
        '--duration', type=float, default=5.0, help='simulated time of each run (s)'
    )
    args = parser.parse_args(argv)
    print(
        f'lockstep paper_baseline, theta 0.2 s, {args.duration:g} s simulated per run, '
        f'{os.cpu_count()} cores'
    )
    print(
        '| vehicles | layout | processes | discovery | start-up to period 0 (s) | '
        'real-time factor | RSS per vehicle process or container (MiB) | '
        'Pss per vehicle process or container (MiB) | total Pss (MiB) | load average (1 min) | '
        'final gaps = platoon sim |'
    )
    print('|---|---|---|---|---|---|---|---|---|---|---|')
    with tempfile.TemporaryDirectory(prefix='platoon_bench_scale_') as work:
        for vehicles in args.vehicles:
            oracle = sim_final_gaps(scenario(Path(work), vehicles, args.duration))
            for layout in args.layouts:
                result = row(Path(work), vehicles, layout, args.duration)
                load_1 = os.getloadavg()[0]
                if 'error' in result:
                    print(
                        f'| {vehicles} | {layout} | | | failed: {result["error"]} | | | | | '
                        f'{load_1:.1f} | |'
                    )
                else:
                    print(
                        f'| {vehicles} | {layout} | {result["processes"]} | '
                        f'{result["discovery"]} | {result["startup_s"]:.1f} | '
                        f'{result["rtf"]:.2f} | {result["rss_mib"]:.0f} | '
                        f'{result["pss_mib"]:.0f} | {result["total_mib"]:.0f} | {load_1:.1f} | '
                        f'{"yes" if result["final_gaps_m"] == oracle else "NO"} |',
                        flush=True,
                    )
    return 0


if __name__ == '__main__':
    sys.exit(main())

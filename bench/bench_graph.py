"""
bench_graph: lockstep speed of the platoon ROS graph beside its bare message probe.

Prints, for paper_delay (10 ms period) in lockstep:

- wall time per period (ms; median and 90th percentile of ``numpy.diff(wall_s)``, the wall times at
  which the plant published each period's ground truth, from its record
  (platoon_ros.graph.recorded.plant_output), the first WARMUP_PERIODS periods dropped), the
  real-time factor (sim time / wall time over those periods) and the CPU time per period (ms, every
  process of the run, from /proc) of the real graph as ``platoon run`` starts it
  (platoon_ros.graph.plan.node_plan and platoon_ros.graph.launcher.Launcher), one process per node
  and composed, 6 vehicles;
- the same for ``--composed`` with 20 and 50 vehicles (a scenario that ``extends: paper_delay``
  with ``vehicles.count`` and the per-vehicle lists adapted, in a temporary directory);
- beside each, the bare probe (bench/graph_probe.py: the same messages, no control work) run
  right after it on the same machine with the same number of periods, and the ratio graph/probe
  of the medians;
- each row ``--repeat`` times, the rows interleaved round after round (one run moves by 10-30 %
  with the machine's load): the medians over the rounds, and the median and range of the
  rounds' graph/probe ratios;
- then the same rows recorded (a recorder process that the lockstep plant waits for, as ``platoon
  run --record`` starts it), each round an unrecorded run right before the recorded one: the
  recorded run's wall time over the unrecorded one's, and each bag checked complete
  (``--recorded-only``: this table alone).

With ``--variants`` it also prints the probe's design variants (one changed design choice per
row, see graph_probe.ProbeConfig), one process per node and composed, median over ``--repeat``
interleaved runs: what each change would gain.

Every run uses a ROS domain of its own (platoon_ros.graph.domains.allocate_domain_id) and is
stopped (SIGINT, then SIGKILL) when it ends, fails or the bench is interrupted. A run that
fails is reported in its row, and the bench goes on. Nothing is asserted: this only prints.

Usage::

    python bench/bench_graph.py [--duration 5] [--large-duration 3] [--sizes 20 50] [--variants]
                                [--recorded-only] [--repeat 3] [--composed-duration 10] [--keep
                                DIR]

(``graph_probe`` is imported from this file's directory, which Python puts first on sys.path.)
"""
import argparse
import os
from pathlib import Path
import shutil
import sys
import tempfile
import time

import graph_probe
from graph_probe import (CpuSampler, ProbeConfig, run_probe, RunError, stop_on_termination,
                         timing_from_wall)
import numpy as np
from platoon_ros.bag.reader import BagReader
from platoon_ros.graph.completeness import missing_messages, relay_lag_periods
from platoon_ros.graph.domains import allocate_domain_id
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.launcher import Launcher
from platoon_ros.graph.monitor import RunMonitor
from platoon_ros.graph.plan import node_plan, recorder_spec
from platoon_ros.graph.recorded import plant_output
from platoon_ros.graph.result import truth_result
from platoon_ros.graph.ros_env import config_path, ros_environment
from platoon_ros.graph.runner import PLANT_OUTPUT
from platoon_ros.graph.scenarios import load, scenario_yaml
import yaml

SCENARIO = 'paper_delay'
#: Wall-clock allowance of a run beyond its periods at 100 ms each (s).
TIMEOUT_MARGIN_S = 60.0
#: Probe design variants of ``--variants`` (graph_probe.ProbeConfig fields): one design choice
#: changed per row, then the changes that gained most, together.
VARIANTS = (
    {},
    {'readings': 1},
    {'relay_clock': 'sim_time'},
    {'relays': 'none'},
    {'qos': 'volatile'},
    {'qos': 'best_effort'},
    {'messages': 'fresh'},
    {'messages': 'reused'},
    {'spin': 'spin_once'},
    {'spin': 'single'},
    {'readings': 1, 'qos': 'volatile'},
    {'readings': 1, 'relays': 'none'},
)


def large_scenario(count, directory, base=SCENARIO):
    """
    Write a scenario of ``count`` vehicles that extends ``base``.

    Write ``<base>_<count>.yaml`` (``extends: base``, ``count`` vehicles, the base's per-vehicle
    gamma and drag repeated along the string) into ``directory`` beside copies of the shipped
    scenarios it extends; return its path. (test/cli/test_recording_backpressure.py uses it too.)
    """
    shipped = config_path('scenarios', f'{base}.yaml').parent
    for path in shipped.glob('*.yaml'):
        shutil.copy(path, directory)
    scenario = load(base)
    gamma, drag = scenario.model.gamma.tolist(), scenario.model.drag.tolist()
    raw = {'extends': base, 'name': f'{base}_{count}',
           'description': f'{base} with {count} vehicles (bench/bench_graph.py)',
           'vehicles': {'count': count, 'gamma': [gamma[k % len(gamma)] for k in range(count)],
                        'drag': [drag[k % len(drag)] for k in range(count)]}}
    path = Path(directory) / f'{base}_{count}.yaml'
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def run_graph(scenario, composed, env, run_dir, record=None):
    """
    Run ``scenario`` through the real graph in lockstep and return its graph_probe.Timing.

    :param env: the children's environment (platoon_ros.graph.ros_env.ros_environment). :param
    record: None, or the scenario as YAML (platoon_ros.graph.scenarios.scenario_yaml): record the
    run as ``platoon run --record`` does (the scenario published on /platoon/scenario, a recorder
    process that the plant waits for, run_dir/bag) and check the bag
    (platoon_ros.graph.completeness.missing_messages).
    :raises RunError: if a node fails, the run does not end in time or its bag lacks a message.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    truth_path = run_dir / PLANT_OUTPUT
    plan = node_plan(scenario, 'lockstep', output_path=truth_path,
                     recorders=int(record is not None))
    recorder = recorder_spec(run_dir / 'bag', 'lockstep') if record is not None else None
    timeout_s = TIMEOUT_MARGIN_S + 0.1 * scenario.duration_s / scenario.control_period_s
    # The nodes get no run_id (they take part in any run); the monitor publishes the scenario for
    # the recorder.
    monitor = RunMonitor(env, int(env['ROS_DOMAIN_ID']), record,
                         'bench') if record is not None else None
    try:
        with Launcher(
            plan, env, run_dir, containers=int(composed), recorder=recorder
        ) as launcher, CpuSampler(launcher.processes) as sampler:
            plant = 'composed' if composed else 'plant'
            status = launcher.wait(plant, timeout_s)
            if status != 0:
                raise RunError(
                    f'the plant exited with status {status}:\n{launcher.log_tail(plant)}')
    finally:
        if monitor is not None:
            monitor.close()
    try:
        truth = plant_output(truth_path, scenario).truth
    except GraphError as err:
        raise RunError(str(err)) from None
    result = truth_result(scenario, truth, 'lockstep')
    if result.collision:
        print(
            f'  ({scenario.name}: collision at t = {result.collision_time_s:.2f} s, timed until '
            'then)',
            file=sys.stderr)
    if record is not None:
        missing = missing_messages(BagReader(run_dir / 'bag'), scenario.n_vehicles,
                                   len(truth.t) - 1, True,
                                   relay_lag_periods=relay_lag_periods(scenario, True))
        if missing:
            raise RunError(f'the bag is incomplete: {"; ".join(missing)}')
    # The wall time at which the plant published each period's ground truth, period 0 at the start.
    return timing_from_wall(truth.wall_s, scenario.control_period_s, sampler.samples)


def probe_config(scenario, periods, **changes):
    """
    Return the probe of ``scenario``'s graph (vehicles, period, theta) for ``periods`` periods.

    With the graph's messaging (graph_probe.ProbeConfig's defaults) but for design ``changes`` (its
    fields).
    """
    return ProbeConfig(vehicles=scenario.n_vehicles, periods=periods,
                       period_s=scenario.control_period_s, delay_periods=scenario.delay_periods,
                       **changes)


def _probe(config, composed, env, run_dir):
    return run_probe(config, env, run_dir, composed, TIMEOUT_MARGIN_S + 0.1 * config.periods)


def _attempt(what, run):
    """Return ``run()``'s Timing, or the first line of the reason it failed (for the table)."""
    try:
        return run()
    except RunError as err:
        reason = str(err).splitlines()[0]
        print(f'  ({what} failed: {err})', file=sys.stderr)
        return f'failed: {reason}'


def _median(runs, field):
    values = [getattr(t, field) for t in runs]
    return float(np.nanmedian(values)) if not np.all(np.isnan(values)) else float('nan')


def _cells(runs):
    """Medians over the runs that did not fail; the first failure if all did."""
    ok = [t for t in runs if not isinstance(t, str)]
    if not ok:
        return f'{runs[0][:44]:<44s}'
    return (
        f'{_median(ok, "median_ms"):7.2f} {_median(ok, "p90_ms"):7.2f} '
        f'{_median(ok, "realtime_factor"):6.2f} '
        f'{_median(ok, "cpu_total_ms"):7.2f}    ')


def _ratio(graphs, probes):
    """
    Return the median and range of graph/probe over the rounds in which neither failed.

    Median and range of graph/probe over the rounds in which neither failed (each graph run against
    the probe run right after it).
    """
    ratios = [g.median_ms / p.median_ms for g, p in zip(graphs, probes)
              if not isinstance(g, str) and not isinstance(p, str)]
    if not ratios:
        return '   -'
    return f'{float(np.median(ratios)):5.2f} ({min(ratios):.2f}-{max(ratios):.2f})'


def _rows(args, work):
    """
    Return the rows of the main and the recorded table.

    ``(scenario, composed, source)`` (source: the scenario's name or file) for 6 vehicles per node
    and composed, then composed for each of ``args.sizes``.
    """
    rows = [(load(SCENARIO, args.duration), False, SCENARIO),
            (load(SCENARIO, args.duration), True, SCENARIO)]
    for count in args.sizes:
        path = str(large_scenario(count, work))
        rows.append((load(path, args.large_duration), True, path))
    return rows


def _layout(composed):
    return 'composed' if composed else 'one process per node'


def _rounds(args, rows, runs):
    """
    ``args.repeat`` rounds over ``rows``.

    In each round every row's ``runs`` one right after the other (the rows interleaved: the
    machine's load moves); ``runs`` are ``(name, run)`` with ``run(row, round_, i)`` returning a
    Timing. Returns per row, per run, the Timing (or the failure) of every round.
    """
    results = {i: [[] for _ in runs] for i in range(len(rows))}
    for round_ in range(args.repeat):
        for i, row in enumerate(rows):
            scenario, composed, _ = row
            for j, (name, run) in enumerate(runs):
                what = f'{name}{_layout(composed)} {scenario.n_vehicles} vehicles'
                results[i][j].append(_attempt(what, lambda: run(row, round_, i)))
    return results


def main_table(args, env, work):
    """
    Return the graph beside its probe.

    6 vehicles per node and composed, composed for ``args.sizes``; ``args.repeat`` interleaved
    rounds, medians printed.
    """
    rows = _rows(args, work)
    print(
        f'{SCENARIO}, lockstep, {rows[0][0].control_period_s * 1e3:g} ms period. Medians over '
        f'{args.repeat} '
        'interleaved rounds (a graph run, then its probe) of: wall ms per period (median, p90) '
        'after '
        f'{graph_probe.WARMUP_PERIODS} warm-up periods; RTF = sim time / wall time; CPU = CPU ms '
        'per period, '
        'all processes; graph/probe of the same round (range over the rounds).')
    header = (
        f'{"layout":<21s} {"veh":>3s} {"nodes":>5s} {"periods":>7s} | {"graph: med":>10s} '
        f'{"p90":>7s} '
        f'{"RTF":>6s} {"CPU":>7s}    | {"probe: med":>10s} {"p90":>7s} {"RTF":>6s} {"CPU":>7s}    '
        '| '
        'graph/probe')
    print(header)
    print('-' * len(header))

    def graph(row, round_, i):
        return run_graph(row[0], row[1], env, work / f'graph_{i}_{round_}')

    def probe(row, round_, i):
        scenario, composed, _ = row
        config = probe_config(scenario,
                              int(round(scenario.duration_s / scenario.control_period_s)))
        return _probe(config, composed, env, work / f'probe_{i}_{round_}')
    results = _rounds(args, rows, [('', graph), ('probe ', probe)])
    for i, (scenario, composed, _) in enumerate(rows):
        periods = int(round(scenario.duration_s / scenario.control_period_s))
        n = scenario.n_vehicles
        graphs, probes = results[i]
        print(
            f'{_layout(composed):<21s} {n:3d} {2 * n:5d} {periods:7d} | {_cells(graphs)} | '
            f'{_cells(probes)} | '
            f'{_ratio(graphs, probes)}', flush=True)


def recorded_table(args, env, work):
    """
    Return the table of recorded against unrecorded runs.

    Recorded against unrecorded runs (``platoon run --record``: a recorder process the lockstep
    plant waits for), the rows of the main table; ``args.repeat`` rounds of an unrecorded run then
    a recorded one, medians printed, and the recorded run's wall time over the unrecorded one's
    (median and range over the rounds).
    """
    rows = _rows(args, work)
    print(
        f'\nrecorded runs, {SCENARIO}, lockstep: medians over {args.repeat} rounds (an unrecorded '
        'run, then a '
        'recorded one) of wall ms per period (median, p90), RTF, CPU ms per period (the recorder '
        'included); '
        'recorded/unrecorded = wall time of the same periods, recorded over unrecorded (range '
        'over the rounds); '
        'each bag checked complete.')
    header = (
        f'{"layout":<21s} {"veh":>3s} {"periods":>7s} | {"plain: med":>10s} {"p90":>7s} '
        f'{"RTF":>6s} '
        f'{"CPU":>7s}    | {"recorded: med":>13s} {"p90":>7s} {"RTF":>6s} {"CPU":>7s}    | '
        'recorded/unrecorded'
    )
    print(header)
    print('-' * len(header))

    def plain(row, round_, i):
        return run_graph(row[0], row[1], env, work / f'plain_{i}_{round_}')

    def recorded(row, round_, i):
        scenario, composed, source = row
        return run_graph(scenario, composed, env, work / f'recorded_{i}_{round_}',
                         scenario_yaml(source, scenario))
    results = _rounds(args, rows, [('', plain), ('recorded ', recorded)])
    for i, (scenario, composed, _) in enumerate(rows):
        periods = int(round(scenario.duration_s / scenario.control_period_s))
        plains, recordeds = results[i]
        ratios = [float(np.sum(r.wall_ms) / np.sum(p.wall_ms)) for p, r in zip(plains, recordeds)
                  if not isinstance(p, str) and not isinstance(r, str)]
        ratio = (f'{float(np.median(ratios)):5.2f} ({min(ratios):.2f}-{max(ratios):.2f})'
                 if ratios else '   -')
        print(
            f'{_layout(composed):<21s} {scenario.n_vehicles:3d} {periods:7d} | {_cells(plains)} | '
            f'{"":3s}{_cells(recordeds)} | {ratio}', flush=True)


def variants_table(args, env, work):
    """
    Return the probe's design variants, per node and composed.

    Median over ``args.repeat`` runs.
    """
    scenario = load(SCENARIO)
    periods = {composed: int(round(duration / scenario.control_period_s))
               for composed, duration in ((False, args.duration), (True, args.composed_duration))}
    print(
        f'\nprobe design variants, {SCENARIO} ({scenario.n_vehicles} vehicles), {periods[False]} '
        'periods per node, '
        f'{periods[True]} composed; medians over {args.repeat} interleaved runs of: wall ms per '
        'period (median, '
        'p90), RTF, CPU ms per period')
    cells = f'{"med":>7s} {"p90":>7s} {"RTF":>6s} {"CPU":>7s}    '
    print(f'{"":<52s} | {"one process per node":<34s}| composed')
    header = f'{"variant (vs the real design)":<52s} | {cells}| {cells}'
    print(header)
    print('-' * len(header))
    results = {}
    for round_ in range(args.repeat):
        for i, changes in enumerate(VARIANTS):
            for composed in (False, True):
                config = probe_config(scenario, periods[composed], **changes)
                timing = _attempt(
                    f'variant {config.differences()}', lambda: _probe(
                        config, composed, env, work / f'variant_{i}_{int(composed)}_{round_}'))
                results.setdefault((i, composed), []).append(timing)
    for i, changes in enumerate(VARIANTS):
        name = ProbeConfig(**changes).differences() or "none: the real graph's messaging"
        cells = [
            _cells(results[(i, composed)]) if any(
                not isinstance(t, str)
                for t in results[(i, composed)]) else f'{"failed":<13s}' + ' ' * 27
            for composed in (False, True)
        ]
        print(f'{name:<52s} | {cells[0]}| {cells[1]}', flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument(
        '--duration', type=float, default=5.0,
        help='sim time of the 6-vehicle runs and the per-node variants (s, default 5)')
    parser.add_argument('--large-duration', type=float, default=3.0,
                        help='sim time of the runs with --sizes vehicles (s, default 3)')
    parser.add_argument('--composed-duration', type=float, default=10.0,
                        help='sim time of the composed variants (s, default 10: they run fast)')
    parser.add_argument('--sizes', type=int, nargs='*', default=[20, 50],
                        help='vehicle counts of the composed runs beyond 6 (default 20 50)')
    parser.add_argument('--variants', action='store_true',
                        help='also print the probe design variants')
    parser.add_argument('--recorded-only', action='store_true',
                        help='print only the table of recorded runs')
    parser.add_argument('--repeat', type=int, default=3,
                        help='interleaved rounds of the table and of the variants '
                        '(default 3)')
    parser.add_argument('--keep', metavar='DIR',
                        help='keep logs and run files here (default: a temp dir, removed)')
    args = parser.parse_args(argv)
    stop_on_termination()
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix='bench_graph_'))
    work.mkdir(parents=True, exist_ok=True)
    started = time.monotonic()
    try:
        with allocate_domain_id() as lease:
            # rcl's log files go to the work directory, not ~/.ros/log (RunMonitor takes them too).
            env = ros_environment(lease.domain_id,
                                  {**os.environ, 'ROS_LOG_DIR': str(work / 'ros_log')})
            print(f'ROS domain {lease.domain_id}, run files in {work}' +
                  ('' if args.keep else ' (removed at the end)'))
            if not args.recorded_only:
                main_table(args, env, work)
            recorded_table(args, env, work)
            if args.variants:
                variants_table(args, env, work)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    print(f'\nbench took {time.monotonic() - started:.0f} s')
    return 0


if __name__ == '__main__':
    sys.exit(main())

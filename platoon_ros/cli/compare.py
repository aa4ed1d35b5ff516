"""
``platoon compare SCENARIO``: every controller x delay combination of a scenario, one table.

Each combination is the scenario with its control law (``--controllers``) and delay theta_s
(``--delays``) replaced, and optionally the leader manoeuvre, the number of vehicles, the actuation
lag and the duration. Each runs offline by default; with ``--ros`` through the ROS graph (lockstep,
every node in one process). The table (collision, smallest gap, spacing errors, string gains,
control effort, saturation; each row names how it ran) goes to stdout and, with the JSON and the
plots, to ``--out`` (with ``--ros`` also each run's directory, ``runs/``).
"""
from pathlib import Path

from platoon_ros.cli.common import add_subcommand, CliError, record_every, write_json
from platoon_ros.cli.outputs import check_output, DIRECTORY, replaced
from platoon_ros.cli.progress import add_quiet_option, progress
from platoon_ros.core.baselines import LAWS
from platoon_ros.core.scenario import read_raw
from platoon_ros.graph.compare import (combination_scenarios, graph_runner, law_spacing_errors,
                                       markdown_table, offline_runner, run_comparison)
from platoon_ros.graph.scenarios import resolve_scenario, scenario_dirs


def add_parser(subparsers):
    p = add_subcommand(subparsers, 'compare',
                       'compare the controllers on one scenario (offline or --ros)', __doc__)
    p.add_argument('scenario', help='scenario name (config/scenarios) or YAML file')
    p.add_argument('--controllers', default='paper,ploeg,path,acc', metavar='LAWS',
                   help=f'comma-separated laws, of {",".join(LAWS)} (default: all)')
    p.add_argument(
        '--delays', default='0', metavar='S,S',
        help='comma-separated theta_s values (s), each a whole '
        'number of control periods (default 0)')
    p.add_argument(
        '--leader', metavar='NAME', help="a leader manoeuvre of the scenario's manoeuvres section "
        '(compare_base: pulses, sinusoid, brake)')
    p.add_argument('--vehicles', type=int, metavar='N',
                   help='vehicles, leader included (vehicles.count)')
    p.add_argument('--lag', type=float, metavar='S',
                   help='actuation lag tau (s, plant.actuation_lag_s)')
    p.add_argument('--duration', type=float, metavar='S', help='override the duration (s)')
    p.add_argument('--settle', type=float, default=0.0, metavar='S',
                   help='leave the first S seconds out of the spacing-error metrics (default 0)')
    p.add_argument('--record-every', type=record_every, default=1, metavar='N',
                   help='keep every N-th control period for the metrics (default 1)')
    p.add_argument(
        '--ros', action='store_true',
        help='run each combination through the ROS graph (lockstep, composed) instead of offline')
    p.add_argument(
        '--out', default='compare_out', metavar='DIR',
        help='directory for comparison.md, comparison.json and the plots (default compare_out)')
    add_quiet_option(p)
    p.set_defaults(run=run)
    return p


def counted(runner, bar):
    """
    Return ``runner`` moving the progress ``bar`` one step per run.

    The bar is cleared during each run, which may print.
    """
    def runner_counted(scenario):
        bar.clear()
        result = runner(scenario)
        bar.update()
        return result
    runner_counted.name = getattr(runner, 'name', 'custom')
    return runner_counted


def run(args, runner=None):
    check_output('--out', args.out, DIRECTORY)
    laws = [x.strip() for x in args.controllers.split(',') if x.strip()]
    try:
        delays = [float(x) for x in args.delays.split(',') if x.strip()]
    except ValueError:
        raise CliError(
            f'--delays: expected comma-separated numbers (s), got {args.delays!r}') from None
    if not laws or not delays:
        raise CliError('--controllers and --delays need at least one value each')
    path = resolve_scenario(args.scenario)
    raw = read_raw(path, scenario_dirs())
    combinations = combination_scenarios(raw, path.name, laws, delays, args.leader, args.vehicles,
                                         args.lag, args.duration)
    out = Path(args.out)
    if runner is None:
        runner = (graph_runner(replaced(out / 'runs'), args.record_every) if args.ros
                  else offline_runner(args.record_every))
    with progress(args, len(combinations), 'runs', combinations[0][2].name) as bar:
        rows, results = run_comparison(combinations, counted(runner, bar), args.settle)
    table = markdown_table(rows)
    first = combinations[0][2]
    title = (
        f'{first.name}: leader {first.leader.kind}, {first.n_vehicles} vehicles, lag '
        f'{first.actuation_lag_s:g} s, '
        f"{rows[0]['duration_s']:g} s, metrics after {args.settle:g} s")
    print(title)
    print(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'comparison.md').write_text(f'{title}\n\n{table}\n')
    write_json(out / 'comparison.json', {'scenario': first.name, 'combinations': rows})
    from platoon_ros.report.plots import plot_comparison_errors, plot_string_gains
    labels = [f'{law}, theta {theta:g} s' for law, theta, _ in combinations]
    errors = [law_spacing_errors(sc, res) for (_, _, sc), res in zip(combinations, results)]
    paths = [plot_comparison_errors([res.t for res in results], errors, labels,
                                    out / 'spacing_errors.png', title, columns=len(delays)),
             plot_string_gains(rows, labels, out / 'string_gains.png', title)]
    print(f"table: {out / 'comparison.md'}\njson: {out / 'comparison.json'}")
    for p in paths:
        print(f'plot: {p}')
    return 0

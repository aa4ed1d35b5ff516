"""``platoon tune SCENARIO --cost g1|g2|g3``: the beta-tuning heuristic of Section VI-A."""
from platoon_ros.cli.common import add_subcommand, CliError, write_json
from platoon_ros.cli.outputs import check_outputs, FILE
from platoon_ros.cli.progress import add_quiet_option, echo, progress
from platoon_ros.core.tuning import COSTS, tune
from platoon_ros.graph.scenarios import load


def add_parser(subparsers):
    p = add_subcommand(subparsers, 'tune',
                       'grid-search the follower gain beta for a cost (Section VI-A)', __doc__)
    p.add_argument('scenario', help='scenario name (config/scenarios) or YAML file')
    p.add_argument('--cost', choices=COSTS, required=True,
                   help='stage cost g1, g2 or g3 of Section VI-A')
    p.add_argument('--grid', type=int, default=10, metavar='N',
                   help='grid points on [alpha, beta-max] (default 10)')
    p.add_argument('--beta-max', type=float, default=200.0, metavar='B',
                   help='upper end of the grid (1/s)')
    p.add_argument('--refine', action='store_true',
                   help='golden-section refinement around the best grid point')
    p.add_argument('--duration', type=float, metavar='S', help='override the horizon (s)')
    p.add_argument('--json', metavar='FILE', help='write the table and best_beta as JSON')
    p.add_argument('--plot', metavar='FILE', help='write the cost-against-beta plot (PNG)')
    add_quiet_option(p)
    p.set_defaults(run=run)
    return p


def run(args):
    check_outputs(('--json', args.json, FILE), ('--plot', args.plot, FILE))
    scenario = load(args.scenario, args.duration)
    print(
        f'{scenario.name}: cost {args.cost}, horizon {scenario.duration_s:g} s, leader '
        f'{scenario.leader.kind}'
    )
    print(f"{'beta (1/s)':>12} {'cost':>14}")

    with progress(args, args.grid, 'runs', f'{scenario.name} {args.cost}') as bar:
        def show(beta, cost):
            if bar.n >= bar.total:  # the refinement's evaluations, after the grid's
                bar.total += 1
            bar.update()
            echo(bar, f'{beta:12.3f} {cost:14.6g}')
        try:
            report = tune(scenario, args.cost, points=args.grid, beta_max=args.beta_max,
                          refine=args.refine, on_evaluation=show)
        except ValueError as err:
            raise CliError(str(err)) from None
    print(f"best_beta {report['best_beta']:.3f} (cost {report['best_cost']:.6g})")
    if report['grid_edge'] == 'alpha':
        alpha = report['grid'][0]['beta']
        print(f'note: the optimum lies at the lower edge of the grid, alpha = {alpha:.3f} 1/s, '
              'below which Theorem 1 does not hold: the cost still falls towards it. --refine '
              'looks closer to alpha; another horizon (--duration) moves the optimum')
    elif report['grid_edge'] == 'beta_max':
        print('note: the optimum lies at the upper edge of the grid, --beta-max '
              f'{args.beta_max:g}: the cost may fall further; raise --beta-max (and --grid) to '
              'look beyond it')
    if args.json:
        print(f'report: {write_json(args.json, report)}')
    if args.plot:
        from platoon_ros.report.plots import plot_tuning
        print(f'plot: {plot_tuning(report, args.plot)}')
    return 0

"""
``platoon sim SCENARIO``: the whole string in one process (the offline simulator).

Prints the run's summary: collision, smallest physical and regulated gap, final gaps, regulated
gaps, relative speeds and speeds, the largest relative speed, the saturated vehicles. ``platoon
run`` and ``platoon report`` compute the same summary by the same function from the ground truth
of their runs, so a lockstep graph run and its bag give the same numbers. The regulated gap is
``y_p(t - theta) - y_k(t)`` of the true positions (with delay compensation), not the law's noisy
readings. On a terminal it shows its progress on stderr (``--quiet``: none).
"""
from platoon_ros.cli.common import (add_subcommand, CliError, format_summary, record_every,
                                    write_json)
from platoon_ros.cli.outputs import check_outputs, DIRECTORY, FILE
from platoon_ros.cli.progress import add_quiet_option, progress
from platoon_ros.core.metrics import summary
from platoon_ros.core.simulator import simulate_continuous, simulate_sampled
from platoon_ros.graph.scenarios import load


def add_parser(subparsers):
    p = add_subcommand(subparsers, 'sim', 'simulate a scenario offline (one process, no ROS)',
                       __doc__)
    p.add_argument('scenario', help='scenario name (config/scenarios) or YAML file')
    p.add_argument('--duration', type=float, metavar='S', help='override the duration (s)')
    p.add_argument('--mode', choices=('sampled', 'continuous'), default='sampled',
                   help='sampled-data loop as the ROS graph runs it (default), or the delay-free '
                        'continuous-time loop with an adaptive solver (long runs)')
    p.add_argument(
        '--sample-period', type=float, metavar='S',
        help='continuous mode: spacing of the output samples (s); default the control period')
    p.add_argument('--record-every', type=record_every, default=1, metavar='N',
                   help='sampled mode: keep every N-th period in the time series (default 1)')
    p.add_argument('--json', metavar='FILE', help='write the summary as JSON')
    p.add_argument('--plots', metavar='DIR', help='write PNG plots like the paper figures')
    add_quiet_option(p)
    p.set_defaults(run=run)
    return p


def run(args):
    check_outputs(('--json', args.json, FILE), ('--plots', args.plots, DIRECTORY))
    scenario = load(args.scenario, args.duration)
    with progress(args, desc=scenario.name,
                  unit='periods' if args.mode == 'sampled' else 'samples') as bar:
        if args.mode == 'sampled':
            result = simulate_sampled(scenario, record_every=args.record_every,
                                      progress=bar)
        else:
            try:
                result = simulate_continuous(scenario, sample_period_s=args.sample_period,
                                             progress=bar)
            except ValueError as err:
                raise CliError(str(err)) from None
    report = summary(scenario, result)
    print(format_summary(report))
    if args.json:
        print(f'summary: {write_json(args.json, report)}')
    if args.plots:
        from platoon_ros.report.plots import plot_run
        for path in plot_run(result, scenario, args.plots):
            print(f'plot: {path}')
    return 0

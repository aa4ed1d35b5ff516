"""
``platoon attack SCENARIO...``: the attack suite against the undefended and the defended law.

Each attack of ``--attacks`` (bias, scale, ramp, replay, freeze, collision; docs/attacks.md) on
follower ``--link``'s incoming link, from ``--start`` for ``--length`` seconds, runs offline with
the own-sensor check off and on, every scenario given its sensors' noise ``--noise``; with
``--ros`` each row runs through the ROS graph in lockstep instead (composed; each run's directory
under ``--out``'s ``runs/``), which gives the same rows bit for bit. The table
(collision, smallest gap from the attack's start, detection delay, detections, false alarms, how
the row ran) goes to stdout and, with the JSON, one plot per scenario of the attacked follower's
gap and one per defended row of every follower's own-sensor residual and threshold
(``<scenario>_<attack>_residuals.png``), to ``--out``.
"""
import math
from pathlib import Path

from platoon_ros.cli.common import add_subcommand, CliError, write_json
from platoon_ros.cli.compare import counted
from platoon_ros.cli.outputs import check_output, DIRECTORY, replaced
from platoon_ros.cli.progress import add_quiet_option, progress
from platoon_ros.core.attack import KINDS
from platoon_ros.core.attack_study import (offline_runner, run_study, STUDY_NOISE, suite,
                                           with_noise)
from platoon_ros.core.sensors import SensorNoise
from platoon_ros.graph.compare import study_runner
from platoon_ros.graph.scenarios import load


#: The options that take a number: flag, default, metavar, help.
_NUMBER_OPTIONS = (
    ('--start', 20.0, 'S', "the attacks' start (s, default 20: the leader's first braking)"),
    ('--length', 10.0, 'S', "the attacks' duration (s, default 10)"),
    ('--duration', None, 'S', "the runs' duration (s; default: the attacks' end + 10 s)"),
    ('--noise', STUDY_NOISE.speed_std_mps, 'STD', 'std of every reading: gap (m), relative speed '
     f'and speed (m/s) (default {STUDY_NOISE.speed_std_mps:g})'),
)


def add_parser(subparsers):
    p = add_subcommand(subparsers, 'attack',
                       'the attack suite against the undefended and the defended law (offline '
                       'or --ros)',
                       __doc__)
    p.add_argument('scenarios', nargs='+', metavar='SCENARIO',
                   help='scenario names (config/scenarios) or YAML files, paper law')
    p.add_argument('--attacks', default=','.join(KINDS), metavar='KINDS',
                   help=f'comma-separated kinds, of {",".join(KINDS)} (default: all)')
    p.add_argument('--link', type=int, default=3, metavar='K',
                   help='the follower whose incoming link is attacked (default 3)')
    for flag, default, metavar, text in _NUMBER_OPTIONS:
        p.add_argument(flag, type=float, default=default, metavar=metavar, help=text)
    p.add_argument('--seed', type=int, metavar='N',
                   help="the noise's seed (default: the scenario's)")
    p.add_argument('--ros', action='store_true',
                   help='run each row through the ROS graph (lockstep, composed) instead of '
                   'offline')
    p.add_argument('--out', default='attack_out', metavar='DIR',
                   help='directory for attacks.md, attacks.json and the plots (default '
                   'attack_out)')
    add_quiet_option(p)
    p.set_defaults(run=run)
    return p


def run(args):
    check_output('--out', args.out, DIRECTORY)
    kinds = [x.strip() for x in args.attacks.split(',') if x.strip()]
    try:
        attacks = suite(kinds, args.link, args.start, args.length)
    except ValueError as err:
        raise CliError(f'--attacks/--link/--start/--length: {err}') from None
    if not (math.isfinite(args.noise) and args.noise >= 0.0):
        raise CliError(f'--noise: expected a std >= 0, got {args.noise!r}')
    noise = SensorNoise(args.noise, args.noise, args.noise)
    duration_s = args.duration or args.start + args.length + 10.0
    scenarios = []
    for name in args.scenarios:
        scenario = load(name)
        if scenario.controller.law != 'paper':
            raise CliError(f'{name}: controller.law: attacks forge u_(k-1), which only the '
                           f"paper's law uses; got {scenario.controller.law!r}")
        if not 1 <= args.link < scenario.n_vehicles:
            raise CliError(f'--link: expected a follower of {scenario.name} in [1, '
                           f'{scenario.n_vehicles - 1}], got {args.link}')
        scenarios.append(with_noise(scenario.with_duration(duration_s), noise, args.seed))
    out = Path(args.out)
    runner = study_runner(replaced(out / 'runs')) if args.ros else offline_runner
    rows, plots = [], []
    with progress(args, 2 * len(attacks) * len(scenarios), 'runs', 'attack') as bar:
        for scenario in scenarios:
            study = run_study(scenario, attacks, runner=counted(runner, bar))
            rows += [row for row, _ in study]
            plots.append((scenario, study))
    title = (f'attacks on link {args.link - 1} -> {args.link} from {args.start:g} s for '
             f'{args.length:g} s; reading noise {args.noise:g}; {duration_s:g} s runs '
             f'({runner.name})')
    table = markdown_table(rows)
    print(title)
    print(table)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'attacks.md').write_text(f'{title}\n\n{table}\n')
    write_json(out / 'attacks.json', {'title': title, 'rows': [row.__dict__ for row in rows]})
    from platoon_ros.report.plots import plot_attack_gaps, plot_residuals
    print(f"table: {out / 'attacks.md'}\njson: {out / 'attacks.json'}")
    for scenario, study in plots:
        path = plot_attack_gaps(study, args.link, out / f'{scenario.name}_gaps.png',
                                f'{scenario.name}: {title}')
        print(f'plot: {path}')
        for (row, result), attack in zip(study[1::2], attacks):  # the defended rows
            residuals = result.extra.get('residuals')
            if residuals is None:
                continue
            path = plot_residuals(
                residuals, result.extra.get('detections'), scenario.control_period_s,
                out / f'{scenario.name}_{row.attack}_residuals.png',
                f'{scenario.name}, {row.attack} attack on link {args.link - 1} -> {args.link}: '
                f'the own-sensor check ({runner.name})', (attack, ))
            print(f'plot: {path}')
    return 0


def markdown_table(rows):
    """Return the study's table in Markdown, one row per scenario, attack and defence."""
    def num(x, fmt='.3g'):
        return '-' if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(
            x, fmt)

    lines = ['| scenario | attack | detector | collision | min gap (m) | detection delay (s) | '
             'detections | false alarms | runner |', '|---|---|---|---|---|---|---|---|---|']
    for r in rows:
        collision = f'yes ({r.collision_time_s:.2f} s)' if r.collision else 'no'
        lines.append(f"| {r.scenario} | {r.attack} | {'on' if r.defended else 'off'} | "
                     f'{collision} | {num(r.min_gap_m, ".3f")} | '
                     f'{num(r.detection_delay_s, ".2f")} | {r.detections} | {r.false_alarms} | '
                     f'{r.runner} |')
    return '\n'.join(lines)

"""Shared pieces of the ``platoon`` subcommands: scenario lookup, JSON output, summary printing."""
import argparse
import json
import math
from pathlib import Path

from platoon_ros.cli.ros_env import config_dirs
from platoon_ros.core.scenario import load_scenario
from platoon_ros.core.simulator import check_record_every
from platoon_ros.core.timing import duration_problem
from platoon_ros.help_text import plain


class CliError(Exception):
    """A bad command line or input file: printed as one line, exit code 2, no traceback."""


def add_subcommand(subparsers, name, summary, doc):
    """
    Add the ``platoon`` subcommand ``name`` and return its parser.

    ``summary`` goes into the command list, ``doc`` (its module docstring) becomes its ``--help``
    description in plain words, paragraphs kept; every error of its command line shows its own
    usage (platoon_ros.cli.main).
    """
    parser = subparsers.add_parser(name, help=summary, description=plain(doc),
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.set_defaults(parser=parser)
    return parser


def record_every(text):
    """
    Return ``--record-every N`` as an int.

    Core's rule (platoon_ros.core.simulator.check_record_every) says what N may be; its error
    becomes argparse's, naming the option.
    """
    try:
        every = int(text)
        check_record_every(every)
    except ValueError:
        raise argparse.ArgumentTypeError(f'expected an integer >= 1, got {text!r}') from None
    return every


def scenario_dirs():
    """
    Return the directories of the package's scenarios: the source tree's, the installed share's.

    They are searched for scenario names, and for the scenario a file ``extends`` when none of
    that name is next to it.
    """
    return [directory / 'scenarios' for directory in config_dirs()]


def resolve_scenario(name_or_path):
    """Path of a scenario given as a file path or as a name under config/scenarios/."""
    path = Path(name_or_path)
    if path.suffix in ('.yaml', '.yml') or path.exists():
        if not path.is_file():
            raise CliError(f'scenario file not found: {path}')
        return path
    for directory in scenario_dirs():
        candidate = directory / f'{name_or_path}.yaml'
        if candidate.is_file():
            return candidate
    known = sorted({p.stem for d in scenario_dirs() if d.is_dir() for p in d.glob('*.yaml')})
    raise CliError(f'unknown scenario {name_or_path!r}: expected a YAML file or one of {known}')


def load(name_or_path, duration_s=None):
    """
    Load a scenario by name or path, with an optional duration override (s, ``--duration``).

    :raises CliError: naming ``--duration`` if the scenario refuses the duration (core's rule,
        platoon_ros.core.timing.duration_problem).
    """
    scenario = load_scenario(resolve_scenario(name_or_path), scenario_dirs())
    if duration_s is not None:
        problem = duration_problem(duration_s, scenario.control_period_s)
        if problem is not None:
            raise CliError(f'--duration {duration_s:g}: {problem}')
        scenario = scenario.with_duration(duration_s)
    return scenario


def write_json(path, data):
    """Write ``data`` as indented JSON (non-finite floats as null), creating parent directories."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_finite(data), indent=2) + '\n')
    return path


def _finite(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    return value


def format_summary(summary):
    """
    Human-readable lines of a run summary (platoon_ros.core.metrics.summary).

    What ``platoon sim``, ``platoon run`` and ``platoon report`` print.
    """
    def row(values, fmt='{:9.4f}'):
        return ' '.join(fmt.format(x) for x in values)
    lines = [
        f"scenario {summary['scenario']} ({summary['mode']}): {summary['vehicles']} vehicles, "
        f"{summary['duration_s']:g} s, theta {summary['theta_s']:g} s",
        f"collision            {summary['collision']}" +
        (f" (follower {summary['collision_follower']} at t = {summary['collision_time_s']:.3f} s)"
         if summary['collision'] else ''),
        f"min gap (m)          {summary['min_gap_m']:.4f}   (regulated "
        f"{summary['min_regulated_gap_m']:.4f})",
        f"final gaps (m)       {row(summary['final_gaps_m'])}",
        f"regulated gaps (m)   {row(summary['final_regulated_gaps_m'])}   (equilibrium "
        f"{summary['equilibrium_gap_m']:.4f})",
        f"final rel. speeds    {row(summary['final_rel_speeds_mps'])}  m/s",
        f"max |rel. speed|     {summary['max_abs_rel_speed_mps']:.4f} m/s",
        f"saturated vehicles   {summary['saturated'] or 'none'}",
    ]
    return '\n'.join(lines)


def format_health(health):
    """Return the one line of a realtime run's health (platoon_ros.core.health): run and report."""
    if not health.degraded:
        return (
            'health: ok: no period held, autonomous or braked by the watchdog, no link message '
            'late, '
            'every control in its period')
    parts = []
    for counts, what in ((health.held, 'periods held'), (health.autonomous, 'periods autonomous'),
                         (health.braked, 'periods braked by the watchdog'),
                         (health.missed, 'controls missed their period')):
        if counts:
            parts.append(f'{sum(counts.values())} {what} (vehicles {sorted(counts)})')
    if health.late:
        parts.append(
            f'{sum(health.late.values())} link messages late ({", ".join(sorted(health.late))})')
    if health.degraded_modes:
        modes = sorted(health.degraded_modes.items())
        parts.append('at its last status ' + ', '.join(
            f'vehicle {k} still in mode {mode}' for k, mode in modes) + ' (not cooperative)')
    if health.missing:
        parts.append(f'no status from {", ".join(health.missing)}')
    if health.detections:
        parts.append(f'{sum(health.detections.values())} detections of a distrusted u_(k-1) '
                     f'(vehicles {sorted(health.detections)})')
    return 'health: DEGRADED: ' + '; '.join(parts)

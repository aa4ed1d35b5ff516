"""Shared pieces of the ``platoon`` subcommands: options, JSON output, summary printing."""
import argparse
import json
import math
from pathlib import Path

from platoon_ros.core.simulator import check_record_every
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
        f"{summary['duration_s']:g} s{_early_end(summary)}, theta {summary['theta_s']:g} s",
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


def _early_end(summary):
    """
    Return why and when a run ended before its scenario's end (`` (stopped at ...)``), or ''.

    A collision ends a run (the plant stops, as the offline simulator does); a bag may hold less
    than the run (a recorder stopped early).
    """
    planned_s = summary.get('scenario_duration_s')
    if planned_s is None or summary['duration_s'] >= planned_s - 1e-9:
        return ''
    why = (f": follower {summary['collision_follower']} collided at t = "
           f"{summary['collision_time_s']:.3f} s" if summary['collision'] else '')
    return f" (stopped at {summary['duration_s']:g} s of {planned_s:g} s{why})"


def format_health(health, external=()):
    """
    Return the one line of a realtime run's health (platoon_ros.core.health): run and report.

    :param external: the run's external vehicles (``--external``): each count they take part in
        says theirs apart, ``(vehicles [0, 1, 2, 4, 5]; external vehicle 3: 150)``.
    """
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
            built_in = sorted(k for k in counts if k not in external)
            theirs = [f'external vehicle {k}: {counts[k]}' for k in sorted(counts)
                      if k in external]
            whose = ([f'vehicles {built_in}'] if built_in else []) + theirs
            parts.append(f'{sum(counts.values())} {what} ({"; ".join(whose)})')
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

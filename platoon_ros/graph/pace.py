"""
The pace of a realtime run: ``auto`` measures it, an explicit one is checked.

Capacity is measured by a calibration before the run's period 0: a short lockstep run of the same
plan (the same scenario, the same processes; :data:`CALIBRATION_S` of simulated time), whose
real-time factor F after start-up is what the graph can do with a barrier. An asynchronous run
needs headroom, so the pace this machine holds is ``min(1, MARGIN * F)``, rounded down to
:data:`PACE_STEP` (at least one step). ``auto`` runs at it; an explicit pace above it is refused
with the pace that would hold, unless forced (which skips the calibration: the user insists, and
the run's own slip says afterwards whether it held; platoon_ros.core.pacing).
"""
import math
import shutil

from platoon_ros.core.pacing import check_pace
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.runner import run_graph

#: Simulated time of the calibration run (s), at most the scenario's duration.
CALIBRATION_S = 2.0
#: The share of the lockstep real-time factor a realtime run is given.
MARGIN = 0.5
#: Paces are rounded down to a multiple of this (simulated s per wall s).
PACE_STEP = 0.05

#: The calibration's run directory, inside the run's own (removed once measured).
CALIBRATION_DIR = 'pace_calibration'


def pace_value(value, option='pace'):
    """Return ``value`` (``auto`` or a number in (0, 1]) checked; GraphError naming ``option``."""
    if value == 'auto':
        return value
    try:
        return check_pace(float(value))
    except (TypeError, ValueError):
        raise GraphError(f'{option}: expected auto or simulated seconds per wall second in '
                         f'(0, 1], got {value!r}') from None


def pace_of_rate(factor):
    """Return the pace a lockstep real-time factor ``factor`` allows: MARGIN * factor, stepped."""
    if not (math.isfinite(factor) and factor > 0):
        raise ValueError(f'factor: expected a real-time factor > 0, got {factor!r}')
    return max(PACE_STEP, min(1.0, math.floor(MARGIN * factor / PACE_STEP) * PACE_STEP))


def calibrate(scenario, containers, run_dir):
    """
    Return the lockstep real-time factor after start-up of ``scenario``'s plan (module docstring).

    :param containers: the run's processes (platoon_ros.graph.runner.run_graph's ``containers``).
    :param run_dir: the run's directory: the calibration runs in its :data:`CALIBRATION_DIR`,
        removed once it has measured.
    """
    short = scenario.with_duration(min(scenario.duration_s, CALIBRATION_S))
    timing = {}
    calibration_dir = run_dir / CALIBRATION_DIR
    run_graph(short, 'lockstep', calibration_dir, containers=containers, timing=timing,
              say=lambda line: None)
    shutil.rmtree(calibration_dir, ignore_errors=True)
    return short.duration_s / timing['run_wall_s']


def choose_pace(requested, force, scenario, containers, run_dir, say=print):
    """
    Return ``(pace, calibrated)`` of a realtime run: the pace to run at, the measured one or None.

    :param requested: ``auto`` or a pace in (0, 1].
    :param force: run at ``requested`` without the calibration.
    :param run_dir: the run's directory (the calibration's goes inside, :func:`calibrate`).
    :param say: where the calibration's line goes.
    :raises GraphError: an explicit pace above what the calibration measured, without ``force``.
    """
    if force:
        if requested == 'auto':
            raise GraphError('force_pace: expected an explicit pace to insist on, got auto')
        return requested, None
    factor = calibrate(scenario, containers, run_dir)
    capacity = pace_of_rate(factor)
    say(f'pace: calibration (lockstep, {min(scenario.duration_s, CALIBRATION_S):g} s): real-time '
        f'factor {factor:.2f}, so this machine holds pace {capacity:g} (margin {MARGIN:g})')
    if requested == 'auto':
        return capacity, capacity
    if requested > capacity:
        raise GraphError(f'pace {requested:g}: this machine holds pace {capacity:g} for this plan '
                         f'(calibration: lockstep real-time factor {factor:.2f}); run at pace '
                         f'{capacity:g}, or insist with --force-pace '
                         '(from Python: force_pace=True)')
    return requested, capacity

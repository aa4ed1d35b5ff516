"""
The comparison study of ``platoon compare`` (and ``platoon check``'s performance table).

Every controller x delay combination of a scenario (:func:`combination_scenarios`), each run by a
runner, offline (:func:`offline_runner`) or through the ROS graph in lockstep
(:func:`graph_runner`), and its metrics as one table row (:func:`combination_metrics`,
:func:`markdown_table`). :func:`study_runner` runs the attack study's rows (``platoon attack
--ros``) through the graph likewise.
"""
import math
from pathlib import Path

import numpy as np

from platoon_ros.core.baselines import LAWS, spacing_error
from platoon_ros.core.metrics import ERROR_FLOOR_M, rms, signal_norms, string_gains
from platoon_ros.core.scenario import scenario_from_dict
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.core.vehicle_model import resistance
from platoon_ros.graph.errors import GraphError


def offline_runner(record_every=1):
    """
    Return a runner through the offline sampled-data simulator.

    Keeping every ``record_every``-th period.
    """
    def runner(scenario):
        return simulate_sampled(scenario, record_every=record_every)
    runner.name = 'offline'
    return runner


def graph_runner(run_root, record_every=1, composed=True):
    """
    Return a runner through the ROS graph in lockstep (:func:`platoon_ros.graph.runner.run_graph`).

    Each run in a directory of its own under ``run_root``; the ground truth is kept at the periods
    the offline runner keeps (:func:`every_nth_period`).
    """
    from platoon_ros.graph.runner import run_graph
    runs = []

    def runner(scenario):
        run_dir = Path(
            run_root) / f'{len(runs):02d}_{scenario.controller.law}_theta{scenario.theta_s:g}'
        runs.append(run_dir)
        result, _ = run_graph(scenario, 'lockstep', run_dir, containers=1 if composed else 0)
        return every_nth_period(result, record_every)
    runner.name = f'ros-lockstep{"-composed" if composed else ""}'
    return runner


def study_runner(run_root, layout='composed'):
    """
    Return a runner of the attack study's rows through the ROS graph in lockstep.

    Through the library's :func:`platoon_ros.graph.run` (``layout`` as it takes it), each run in a
    directory of its own under ``run_root``; returns the run's SimResult, whose
    ``extra['detections']`` (the followers' own-sensor detections, from /diagnostics) the study's
    rows count (platoon_ros.core.attack_study.run_study).
    """
    from platoon_ros.graph.api import run
    runs = []

    def runner(scenario):
        attack = scenario.attacks[0].kind if scenario.attacks else 'none'
        detector = 'on' if scenario.options.detector else 'off'
        run_dir = Path(run_root) / f'{len(runs):02d}_{scenario.name}_{attack}_detector_{detector}'
        runs.append(run_dir)
        return run(scenario, 'lockstep', layout=layout, run_dir=run_dir).sim_result
    runner.name = f'ros-lockstep{"-composed" if layout == "composed" else ""}'
    return runner


def every_nth_period(result, n):
    """
    Keep ``result``'s time series at periods 0, n, 2n, ... and the last.

    As :func:`~platoon_ros.core.simulator.simulate_sampled` records them (statistics unchanged).
    """
    return result.every_nth(n)


def combination_scenarios(raw, source, laws, delays_s, leader=None, vehicles=None, lag_s=None,
                          duration_s=None):
    """
    ``[(law, theta_s, Scenario)]`` for every law and delay, from a raw scenario mapping.

    :param leader: name of a manoeuvre in the scenario's ``manoeuvres`` section, or None.
    Raises GraphError for an unknown law or manoeuvre, ScenarioError for an invalid combination.
    """
    for law in laws:
        if law not in LAWS:
            raise GraphError(f'--controllers: unknown law {law!r}; expected some of {list(LAWS)}')
    base = dict(raw)
    if leader is not None:
        manoeuvres = raw.get('manoeuvres') or {}
        if leader not in manoeuvres:
            raise GraphError(
                f'--leader: {source} has no manoeuvre {leader!r}; it has {sorted(manoeuvres)}')
        base['leader'] = manoeuvres[leader]
    if vehicles is not None:
        base['vehicles'] = {**raw['vehicles'], 'count': vehicles}
    if lag_s is not None:
        base['plant'] = {**raw.get('plant', {}), 'actuation_lag_s': lag_s}
    if duration_s is not None:
        base['duration_s'] = duration_s
    combinations = []
    for law in laws:
        for theta in delays_s:
            one = {
                **base, 'theta_s': theta,
                'controller': {
                    **(base.get('controller') or {}), 'law': law
                }
            }
            combinations.append((law, theta, scenario_from_dict(one, source=source)))
    return combinations


def law_spacing_errors(scenario, result):
    """Each follower's spacing error (m, samples x followers) relative to its law's desired gap."""
    regulated = result.z_reg if scenario.controller.law == 'paper' else result.gaps_m
    return spacing_error(scenario.controller, regulated, result.v[:, 1:],
                         scenario.equilibrium_gap_m)


def combination_metrics(scenario, result, settle_s=0.0):
    """
    Return the comparison's numbers for one run, as a JSON-ready dict.

    The spacing error is each law's own (:func:`~platoon_ros.core.baselines.spacing_error`: the
    regulated gap minus the potential's minimum for the paper's law, the physical gap minus ``r +
    h*v_k`` or the constant spacing for the others), over the samples after ``settle_s``.
    ``string_gain_peak``/``_l2`` per follower 2..n (:func:`~platoon_ros.core.metrics.string_gains`;
    None where the predecessor's peak error is below
    :data:`~platoon_ros.core.metrics.ERROR_FLOOR_M`, i.e. rounding), ``head_to_tail`` the last
    follower's norm over the first's (likewise); ``control_effort_rms_mps2`` the RMS of the
    commanded acceleration ``u_k + f_k(v_k)`` of the followers (the resistance compensation left
    out, so the laws compare on what they ask beyond holding speed), over the samples whose command
    was applied: all but the last (the final state; a graph run has no command there).
    """
    law = scenario.controller.law
    errors = law_spacing_errors(scenario, result)
    kept = result.t >= settle_s
    errors = errors[kept]
    dt_s = float(result.t[1] - result.t[0]) if len(result.t) > 1 else scenario.control_period_s
    gains_l2, gains_peak = string_gains(errors, dt_s)
    l2, peak = signal_norms(errors, dt_s)
    own, _ = scenario.follower_models()
    effort = (result.u[:, 1:] + resistance(result.v[:, 1:], own))[:-1]
    with np.errstate(divide='ignore', invalid='ignore'):
        head_l2, head_peak = (l2[-1] / l2[0],
                              peak[-1] / peak[0]) if peak[0] >= ERROR_FLOOR_M else (np.nan, np.nan)
    return {
        'law': law,
        'theta_s': scenario.theta_s,
        'leader': scenario.leader.kind,
        'vehicles': scenario.n_vehicles,
        'actuation_lag_s': scenario.actuation_lag_s,
        'duration_s': float(result.t[-1]),
        'settle_s': settle_s,
        'collision': bool(result.collision),
        'collision_time_s': float(result.collision_time_s) if result.collision else None,
        'collision_follower': int(result.collision_follower) if result.collision else None,
        'min_gap_m': float(np.min(result.min_gaps_m)),
        'spacing_error_rms_m': _float(rms(errors.ravel())),
        'spacing_error_max_m': _float(np.max(np.abs(errors))) if errors.size else None,
        'spacing_error_max_per_follower_m': _floats(peak),
        'string_gain_peak': _floats(gains_peak),
        'string_gain_l2': _floats(gains_l2),
        'max_string_gain_peak': _float(np.nanmax(gains_peak))
        if np.any(np.isfinite(gains_peak)) else None,
        'head_to_tail_peak': _float(head_peak),
        'head_to_tail_l2': _float(head_l2),
        'control_effort_rms_mps2': _float(rms(effort.ravel())),
        'saturated': [int(k) for k in np.flatnonzero(result.saturated)],
    }


def run_comparison(combinations, runner, settle_s=0.0):
    """
    Run every ``(law, theta, scenario)`` through ``runner``.

    Returns ``(rows, results)``, each row naming the runner (its ``name`` attribute: ``offline``,
    ``ros-lockstep-composed``...).
    """
    rows, results = [], []
    for _, _, scenario in combinations:
        result = runner(scenario)
        rows.append({
            **combination_metrics(scenario, result, settle_s), 'runner': getattr(
                runner, 'name', 'custom')
        })
        results.append(result)
    return rows, results


def markdown_table(rows):
    """Return the comparison table in Markdown, one row per combination."""
    def num(x, fmt='.3g'):
        return '-' if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(
            x, fmt)

    lines = [
        '| law | theta (s) | collision | min gap (m) | spacing error RMS (m) | max (m) | string '
        'gains (peak, '
        'followers 2..n) | head-to-tail (peak) | control effort RMS (m/s^2) | saturated | runner '
        '|',
        '|---|---|---|---|---|---|---|---|---|---|---|'
    ]
    for r in rows:
        collision = 'no'
        if r['collision']:
            collision = f"yes (follower {r['collision_follower']}, {r['collision_time_s']:.2f} s)"
        gains = ' '.join(num(g, '.3f') for g in r['string_gain_peak'])
        lines.append(
            f"| {r['law']} | {r['theta_s']:g} | {collision} | {num(r['min_gap_m'], '.3f')} | "
            f"{num(r['spacing_error_rms_m'])} | {num(r['spacing_error_max_m'])} | {gains} | "
            f"{num(r['head_to_tail_peak'], '.3f')} | {num(r['control_effort_rms_mps2'])} | "
            f"{', '.join(map(str, r['saturated'])) or 'none'} | {r.get('runner', '-')} |")
    return '\n'.join(lines)


def _float(x):
    x = float(x)
    return x if math.isfinite(x) else None


def _floats(values):
    return [_float(x) for x in np.asarray(values)]

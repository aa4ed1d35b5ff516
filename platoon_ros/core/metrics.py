"""
Metrics of a run, from its :class:`~platoon_ros.core.simulator.SimResult`.

The offline simulator's, a graph run's and a recorded bag's are all
:func:`~platoon_ros.core.simulator.result_from_truth` of the run's ground truth.

:func:`summary` gives the keys every run reports (``platoon sim``, ``platoon run``, ``platoon
report``); :func:`follower_metrics` the per-follower numbers of ``platoon report``; the other
functions are the building blocks (spacing errors, norms, string-stability gains, Lyapunov-bound
checks).
"""
import warnings

import numpy as np

from platoon_ros.core.lyapunov import local_lyapunov, lyapunov_rate_bound

#: A string is string stable in a norm when every gain ``||e_k|| / ||e_{k-1}||`` is at most this:
#: a larger gain (even 1.0045) means that follower amplifies its predecessor's spacing error.
STRING_STABLE_GAIN = 1.0
#: Spacing errors (m) whose peak stays below this are rounding, not a signal (the paper's law
#: started at its equilibrium keeps them near 1e-7 m, PATH at theta = 0 likewise): a string gain
#: against a predecessor whose peak error is below it is no ratio of signals and is left out (NaN),
#: and the plots draw such errors as a band, not as lines.
ERROR_FLOOR_M = 1e-6
#: How far the finite-difference rate of ``L_k`` may exceed Theorem 1's bound before a sample
#: counts as a violation (m^2/s^3, the unit of ``dL_k/dt``).
LYAPUNOV_TOLERANCE = 1e-6


def string_stable(gain):
    """Whether a string gain (NaN or None: unknown) shows string stability in its norm."""
    return gain is not None and bool(np.isfinite(gain)) and gain <= STRING_STABLE_GAIN


def summary(scenario, result):
    """
    Summary of a :class:`~platoon_ros.core.simulator.SimResult` as a JSON-ready dict.

    What ``platoon sim``, ``platoon run`` and ``platoon report`` print, each of
    :func:`~platoon_ros.core.simulator.result_from_truth` of the run's ground truth.

    Keys: ``scenario``, ``mode``, ``vehicles`` (n + 1), ``duration_s`` (simulated: shorter than
    ``scenario_duration_s`` when a collision ended the run, or a bag holds less), ``theta_s``,
    ``collision`` (bool), ``collision_time_s``, ``collision_follower``, ``min_gap_m`` (over every
    period and follower), ``min_gaps_m`` (per follower), ``min_regulated_gap_m`` (the smallest
    regulated gap: at or below zero the potential is singular), ``final_gaps_m`` (physical gaps
    ``y_p - y_k`` of followers 1..n to their lane predecessors p), ``final_regulated_gaps_m`` (the
    gaps the laws regulate: ``y_p(t - theta) - y_k(t)`` with delay compensation),
    ``equilibrium_gap_m``, ``final_rel_speeds_mps``, ``final_speeds_mps``,
    ``max_abs_rel_speed_mps``, ``saturated`` (indices of vehicles whose command hit an actuator
    limit while in the lane: the theorems do not hold there). A follower outside the lane at the
    end has NaN final values (null in JSON); one never in the lane NaN minima.
    """
    return {
        'scenario': scenario.name,
        'mode': result.mode,
        'vehicles': scenario.n_vehicles,
        'duration_s': float(result.t[-1]),
        'scenario_duration_s': scenario.duration_s,
        'theta_s': scenario.theta_s,
        'collision': bool(result.collision),
        'collision_time_s': None if not result.collision else float(result.collision_time_s),
        'collision_follower': None if not result.collision else int(result.collision_follower),
        'min_gap_m': _nanmin(result.min_gaps_m),
        'min_gaps_m': _floats(result.min_gaps_m),
        'min_regulated_gap_m': _nanmin(result.min_regulated_gaps_m),
        'final_gaps_m': _floats(result.gaps_m[-1]),
        'final_regulated_gaps_m': _floats(result.z_reg[-1]),
        'equilibrium_gap_m': scenario.equilibrium_gap_m,
        'final_rel_speeds_mps': _floats(result.rel_speeds_mps[-1]),
        'final_speeds_mps': _floats(result.v[-1]),
        'max_abs_rel_speed_mps': float(result.max_abs_rel_speed_mps),
        'saturated': [int(k) for k in np.flatnonzero(result.saturated)],
    }


def spacing_errors(result, equilibrium_gap_m):
    """Regulated spacing errors ``z_reg - delta`` (m), samples x followers."""
    return result.z_reg - equilibrium_gap_m


def signal_norms(signal, dt_s):
    """
    Return the L2 norm and peak norm of each column of ``signal``.

    L2 norm (``sqrt(integral e^2 dt)``) and peak norm (``max |e|``) of each column of ``signal``.
    """
    signal = np.nan_to_num(signal)
    return np.sqrt(np.sum(np.square(signal), axis=0) * dt_s), np.max(np.abs(signal), axis=0)


def string_gains(errors, dt_s, predecessors=None):
    """
    String-stability gains per follower k >= 2.

    ``||e_k|| / ||e_p||`` in the L2 and peak norms, p the vehicle ahead of k: k - 1, or
    ``predecessors[k - 1]`` (a lane order, -1 outside the lane).

    A string is string stable (in that norm) when every gain is at most
    :data:`STRING_STABLE_GAIN`. Returns ``(l2_gains, peak_gains)``, one entry per follower from
    the second on; NaN for a follower behind the leader or outside the lane, and where the
    predecessor's peak error is below :data:`ERROR_FLOOR_M` (rounding, no signal to compare with).
    """
    l2, peak = signal_norms(errors, dt_s)
    count = len(l2)
    ahead = np.arange(count) if predecessors is None else np.asarray(predecessors, dtype=int)
    ahead = ahead[1:]  # followers 2..n: their predecessor's vehicle index
    column = np.maximum(ahead - 1, 0)
    signal = (ahead >= 1) & (peak[column] >= ERROR_FLOOR_M)
    with np.errstate(divide='ignore', invalid='ignore'):
        return tuple(np.where(signal, norm[1:] / norm[column], np.nan) for norm in (l2, peak))


def lane_order(predecessors):
    """
    Return the vehicle indices in lane order, leader first.

    From each follower's predecessor (-1 outside).
    """
    order = [0]
    behind = {int(p): k for k, p in enumerate(predecessors, start=1) if p >= 0}
    while order[-1] in behind:
        order.append(behind[order[-1]])
    return order


def lyapunov_series(result, scenario):
    """
    Return ``L_k(t) = V(||z||_sigma) + z_v^2/2`` of the regulated measurements.

    ``L_k(t) = V(||z||_sigma) + z_v^2/2`` (samples x followers) of the regulated measurements.
    """
    return local_lyapunov(result.z_reg, result.zv_reg, scenario.gains.sigma,
                          scenario.gains.potential_c)


def lyapunov_violation_samples(result, scenario, tolerance=LYAPUNOV_TOLERANCE):
    """
    Flag the samples where L_k rises faster than Theorem 1 allows.

    Boolean, intervals x followers: where the finite-difference rate of L_k over
    the interval from sample i to i + 1 exceeds Theorem 1's bound ``(alpha_p - beta_k) * z_v^2``
    (p the lane predecessor, z_v at the interval's middle) by more than ``tolerance``.

    The bound is of the continuous-time, delay-free loop (NOTES.md); the run is sampled, so the
    check flags where the two part: the first control period (the controls are held over it
    while the gaps start far from equilibrium and L_k falls fastest), a few periods of the first
    transient, and with theta > 0 every period of the first theta seconds, where the regulated
    gap ``y_{k-1}(t - theta) - y_k(t)`` uses the history before t = 0 (``history: frozen``: the
    position held while its speed is not zero) instead of a trajectory.
    """
    lyap = lyapunov_series(result, scenario)
    dt = np.diff(result.t)[:, None]
    rate = np.diff(lyap, axis=0) / dt
    zv_mid = 0.5 * (result.zv_reg[1:] + result.zv_reg[:-1])
    alpha_predecessor = scenario.alphas()[np.maximum(result.predecessors[1:], 0)]
    bound = lyapunov_rate_bound(zv_mid, alpha_predecessor, scenario.gains.beta)
    return rate > bound + tolerance


def lyapunov_bound_violations(result, scenario, tolerance=LYAPUNOV_TOLERANCE):
    """
    Count the samples per follower where ``L_k`` rises faster than Theorem 1's bound.

    The samples of :func:`lyapunov_violation_samples`, counted per follower.
    """
    return np.sum(lyapunov_violation_samples(result, scenario, tolerance), axis=0)


def rms(signal):
    """
    Return the root mean square of each column of ``signal`` over its finite samples.

    Root mean square of each column of ``signal`` over its finite samples (NaN if it has none).
    """
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)  # an all-NaN column gives NaN
        return np.sqrt(np.nanmean(np.square(np.asarray(signal, dtype=float)), axis=0))


def peak(signal):
    """``max |x|`` of each column of ``signal`` over its finite samples (NaN if it has none)."""
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        return np.nanmax(np.abs(np.asarray(signal, dtype=float)), axis=0)


def follower_metrics(result, scenario):
    """
    Per-follower metrics of a run sampled every control period, as a JSON-ready dict.

    Lists run over followers 1..n unless said otherwise:

    - ``spacing_error_rms_m``, ``spacing_error_max_m``: RMS and ``max |e_k|`` of the spacing error
      ``e_k = z_reg - delta`` (:func:`spacing_errors`: the regulated gap minus the equilibrium
      gap).
    - ``rel_speed_rms_mps``, ``rel_speed_max_mps``: the same of the relative speed ``v_{k-1} -
      v_k``.
    - ``local_control_rms_mps2``, ``local_control_max_mps2``: the same of ``u_k^l``.
    - ``spacing_error_l2``, ``spacing_error_peak_m``: the norms of :func:`signal_norms` (L2 in
      m s^(1/2)).
    - ``string_gain_l2``, ``string_gain_peak``: :func:`string_gains`, followers 2..n (each against
      its lane predecessor at the end of the run; at most 1 everywhere is string stable in that
      norm).
    - ``head_to_tail_l2``, ``head_to_tail_peak``: the last follower's norm over the first's (in the
      lane order at the end of the run).
    - ``lyapunov_bound_violations``: :func:`lyapunov_bound_violations`, samples per follower;
      ``lyapunov_violations_in_history``: those of them in the first theta seconds (the regulated
      gap still uses the history before t = 0); ``lyapunov_last_violation_s``: the time of the
      last one (s; None without any).
    """
    dt_s = scenario.control_period_s
    errors = spacing_errors(result, scenario.equilibrium_gap_m)
    l2, peak_norm = signal_norms(errors, dt_s)
    final = result.predecessors[-1]
    gains_l2, gains_peak = string_gains(errors, dt_s, final)
    order = lane_order(final)
    violations = lyapunov_violation_samples(result, scenario)
    history = result.t[:-1] < scenario.theta_s - 0.5 * dt_s
    head_to_tail_l2 = head_to_tail_peak = float('nan')  # no follower in the lane at the end
    if len(order) > 1:
        first, last = order[1] - 1, order[-1] - 1
        with np.errstate(divide='ignore', invalid='ignore'):
            head_to_tail_l2, head_to_tail_peak = l2[last] / l2[first], peak_norm[last] / peak_norm[
                first]
    return {
        'spacing_error_rms_m': _floats(rms(errors)),
        'spacing_error_max_m': _floats(peak(errors)),
        'rel_speed_rms_mps': _floats(rms(result.rel_speeds_mps)),
        'rel_speed_max_mps': _floats(peak(result.rel_speeds_mps)),
        'local_control_rms_mps2': _floats(rms(result.u_local)),
        'local_control_max_mps2': _floats(peak(result.u_local)),
        'spacing_error_l2': _floats(l2),
        'spacing_error_peak_m': _floats(peak_norm),
        'string_gain_l2': _floats(gains_l2),
        'string_gain_peak': _floats(gains_peak),
        'head_to_tail_l2': float(head_to_tail_l2),
        'head_to_tail_peak': float(head_to_tail_peak),
        'lyapunov_bound_violations': [int(x) for x in np.sum(violations, axis=0)],
        'lyapunov_violations_in_history': [int(x) for x in np.sum(violations[history], axis=0)],
        'lyapunov_last_violation_s': [float(result.t[np.flatnonzero(column)[-1]]) if column.any()
                                      else None for column in violations.T],
    }


def _floats(values):
    return [float(x) for x in np.asarray(values)]


def _nanmin(values):
    """Return the smallest finite entry of ``values`` as a float (NaN if there is none)."""
    finite = np.asarray(values, dtype=float)
    finite = finite[np.isfinite(finite)]
    return float(finite.min()) if finite.size else float('nan')

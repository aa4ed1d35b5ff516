"""Metrics of a run, computed the same way from the offline simulator and from a recorded graph run.

:func:`summary` gives the keys every run reports (``platoon sim``, ``platoon run``, ``platoon
report``); the other functions are the building blocks (spacing errors, string-stability gains,
Lyapunov-bound checks).
"""
import numpy as np

from platoon_ros.core.lyapunov import local_lyapunov, lyapunov_rate_bound


def summary(scenario, result):
    """Summary of a :class:`~platoon_ros.core.simulator.SimResult` as a JSON-ready dict.

    Keys: ``scenario``, ``mode``, ``vehicles`` (n + 1), ``duration_s`` (simulated), ``theta_s``,
    ``collision`` (bool), ``collision_time_s``, ``collision_follower``, ``min_gap_m`` (over every
    period and follower), ``min_gaps_m`` (per follower), ``min_regulated_gap_m`` (the smallest gap
    a law regulated: at or below zero the potential is singular), ``final_gaps_m`` (physical gaps
    ``y_{k-1} - y_k`` of followers 1..n), ``final_regulated_gaps_m`` (the gaps each law regulates:
    ``y_{k-1}(t - theta) - y_k(t)`` with delay compensation), ``equilibrium_gap_m``,
    ``final_rel_speeds_mps``, ``final_speeds_mps``, ``max_abs_rel_speed_mps``, ``saturated``
    (indices of vehicles whose command hit an actuator limit: the theorems do not hold there).
    """
    gaps = result.gaps_m
    return {
        'scenario': scenario.name,
        'mode': result.mode,
        'vehicles': scenario.n_vehicles,
        'duration_s': float(result.t[-1]),
        'theta_s': scenario.theta_s,
        'collision': bool(result.collision),
        'collision_time_s': None if not result.collision else float(result.collision_time_s),
        'collision_follower': None if not result.collision else int(result.collision_follower),
        'min_gap_m': float(np.min(result.min_gaps_m)),
        'min_gaps_m': _floats(result.min_gaps_m),
        'min_regulated_gap_m': float(np.min(result.min_regulated_gaps_m)),
        'final_gaps_m': _floats(gaps[-1]),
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
    """L2 norm (``sqrt(integral e^2 dt)``) and peak norm (``max |e|``) of each column of ``signal``."""
    signal = np.nan_to_num(signal)
    return np.sqrt(np.sum(np.square(signal), axis=0) * dt_s), np.max(np.abs(signal), axis=0)


def string_gains(errors, dt_s):
    """String-stability gains per follower k >= 2: ``||e_k|| / ||e_{k-1}||`` in the L2 and peak norms.

    A string is string stable (in that norm) when every gain is at most 1. Returns
    ``(l2_gains, peak_gains)``, one entry per follower from the second on.
    """
    l2, peak = signal_norms(errors, dt_s)
    with np.errstate(divide='ignore', invalid='ignore'):
        return l2[1:] / l2[:-1], peak[1:] / peak[:-1]


def lyapunov_series(result, scenario):
    """``L_k(t) = V(||z||_sigma) + z_v^2/2`` (samples x followers) of the regulated measurements."""
    return local_lyapunov(result.z_reg, result.zv_reg, scenario.gains.sigma, scenario.gains.potential_c)


def lyapunov_bound_violations(result, scenario, tolerance=1e-6):
    """Samples where the finite-difference rate of ``L_k`` exceeds Theorem 1's bound
    ``(alpha_{k-1} - beta_k) * z_v^2`` by more than ``tolerance``; returns a count per follower."""
    lyap = lyapunov_series(result, scenario)
    dt = np.diff(result.t)[:, None]
    rate = np.diff(lyap, axis=0) / dt
    zv_mid = 0.5 * (result.zv_reg[1:] + result.zv_reg[:-1])
    bound = lyapunov_rate_bound(zv_mid, scenario.alphas()[:-1], scenario.gains.beta)
    return np.sum(rate > bound + tolerance, axis=0)


def _floats(values):
    return [float(x) for x in np.asarray(values)]

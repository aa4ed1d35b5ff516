"""
Gain tuning heuristic of Section VI-A: one beta shared by every follower, chosen on a grid.

The cost of a run is a stage cost integrated over time (trapezoid rule over the control periods)
and averaged over the followers, with ``z`` the physical gap (m), ``z_v`` the relative speed (m/s)
and ``u^l`` the local control (m/s^2):

    g1 = z_v^2 + (u^l)^2
    g2 = g1 + 100/|z|
    g3 = 30/|z| + z_v^2 + (u^l)^2

The grid spans ``[alpha, beta_max]`` with alpha the largest ``alpha_{k-1}`` of the string (the
boundary of Theorem 1, included as in the paper). Which beta wins depends on the horizon and the
leader profile, so every result carries both.

Delay-free scenarios are costed on the continuous-time loop, as in the paper: a sampled-data loop
with period h is itself near instability once ``beta*h`` approaches 2 (beta = 200 at h = 10 ms),
which would measure the sampling rather than the law. With theta > 0 the sampled-data loop is used;
keep ``beta_max * control_period_s`` well below 2 there.
"""
from dataclasses import replace
import math

import numpy as np
from platoon_ros.core.simulator import simulate_continuous, simulate_sampled

COSTS = ('g1', 'g2', 'g3')


def stage_cost(cost, z, z_v, u_local):
    """Stage cost ``g1``, ``g2`` or ``g3`` of Section VI-A (elementwise)."""
    effort = np.square(z_v) + np.square(u_local)
    if cost == 'g1':
        return effort
    if cost == 'g2':
        return effort + 100.0 / np.abs(z)
    if cost == 'g3':
        return 30.0 / np.abs(z) + effort
    raise ValueError(f'cost: expected one of {COSTS}, got {cost!r}')


def run_cost(result, cost):
    """Stage cost integrated over the run (trapezoid rule) and averaged over the followers."""
    g = stage_cost(cost, result.gaps_m, result.rel_speeds_mps, result.u_local)
    return float(np.mean(np.trapezoid(g, result.t, axis=0)))


def with_beta(scenario, beta):
    """Return the scenario with every follower's gain set to ``beta`` (1/s)."""
    gains = replace(scenario.gains, beta=np.full(scenario.n_followers, float(beta)))
    return replace(scenario, gains=gains)


def simulation_mode(scenario):
    """``continuous`` for delay-free scenarios without sensor noise, else ``sampled``."""
    if scenario.theta_s == 0.0 and not scenario.sensors.enabled:
        return 'continuous'
    return 'sampled'


def beta_cost(scenario, beta, cost):
    """
    Return the cost of a run of ``scenario`` with every follower at gain ``beta``.

    Cost of a run of ``scenario`` with every follower at gain ``beta`` (see
    :func:`simulation_mode`).

    A run that collides costs ``inf``.
    """
    tuned = with_beta(scenario, beta)
    if simulation_mode(scenario) == 'continuous':
        result = simulate_continuous(tuned, rtol=1e-8, atol=1e-8)
    else:
        result = simulate_sampled(tuned)
    if result.collision:
        return math.inf
    return run_cost(result, cost)


def beta_grid(scenario, points, beta_max):
    """``points`` gains evenly spaced on ``[alpha, beta_max]``; alpha = max_k alpha_{k-1} (1/s)."""
    alpha = float(np.max(scenario.alphas()[:-1]))
    if not beta_max > alpha:
        raise ValueError(f'beta_max: expected more than alpha = {alpha:.4g}, got {beta_max}')
    if points < 2:
        raise ValueError(f'grid: expected at least 2 points, got {points}')
    return np.linspace(alpha, beta_max, points)


def golden_section(f, lo, hi, tolerance):
    """
    Minimise a unimodal ``f`` on ``[lo, hi]`` by golden-section search.

    Returns ``(x, f(x), evaluations)``.
    """
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = f(c), f(d)
    evaluations = [(c, fc), (d, fd)]
    while b - a > tolerance:
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - ratio * (b - a)
            fc = f(c)
            evaluations.append((c, fc))
        else:
            a, c, fc = c, d, fd
            d = a + ratio * (b - a)
            fd = f(d)
            evaluations.append((d, fd))
    best = min(evaluations, key=lambda e: e[1])
    return best[0], best[1], evaluations


def tune(scenario, cost, points=10, beta_max=200.0, refine=False, tolerance=0.5,
         on_evaluation=None):
    """
    Grid search (and optional golden-section refinement around the best grid cell) for beta.

    :param on_evaluation: called with ``(beta, cost)`` after every run (progress reporting).
    Returns a dict: ``cost``, ``mode``, ``horizon_s``, ``leader`` (profile kind), ``grid`` (list of
    ``{beta, cost}``), ``refined`` (list, empty without refinement), ``best_beta``, ``best_cost``,
    ``grid_edge`` (:func:`grid_edge`: ``'alpha'`` or ``'beta_max'`` when the best beta lies at
    that end of the grid, within ``tolerance``; None inside it).
    """
    if cost not in COSTS:
        raise ValueError(f'cost: expected one of {COSTS}, got {cost!r}')

    def evaluate(beta):
        value = beta_cost(scenario, beta, cost)
        if on_evaluation is not None:
            on_evaluation(beta, value)
        return value

    grid = beta_grid(scenario, points, beta_max)
    table = [(float(b), evaluate(b)) for b in grid]
    best_beta, best_cost = min(table, key=lambda e: e[1])
    refined = []
    if refine:
        i = int(np.argmin([c for _, c in table]))
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
        beta, value, refined = golden_section(evaluate, float(lo), float(hi), tolerance)
        if value < best_cost:
            best_beta, best_cost = beta, value
    return {
        'scenario': scenario.name,
        'cost': cost,
        'mode': simulation_mode(scenario),
        'horizon_s': scenario.duration_s,
        'leader': scenario.leader.kind,
        'grid': [{'beta': b, 'cost': c} for b, c in table],
        'refined': [{'beta': float(b), 'cost': float(c)} for b, c in refined],
        'best_beta': float(best_beta),
        'best_cost': float(best_cost),
        'grid_edge': grid_edge(float(best_beta), float(grid[0]), float(grid[-1]), tolerance),
    }


def grid_edge(best_beta, low, high, tolerance):
    """
    Return which end of the grid ``[low, high]`` (1/s) the best beta lies at, or None.

    ``'alpha'`` within ``tolerance`` (1/s) of ``low`` (alpha: Theorem 1 needs beta > alpha, so the
    grid cannot go lower), ``'beta_max'`` within it of ``high``: the cost may fall further beyond
    it, and the optimum is that of the grid, not of the cost.
    """
    if best_beta - low <= tolerance:
        return 'alpha'
    if high - best_beta <= tolerance:
        return 'beta_max'
    return None

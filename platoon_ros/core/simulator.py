"""Offline simulation of a whole string in one process: the oracle the distributed run must match.

Two modes:

sampled-data (:func:`simulate_sampled`)
    What the ROS graph does: every control period the sensors are read, every vehicle computes
    its control with the core law (leader first), the plant applies the controls with actuator
    limits (and the actuation lag, if any) and integrates one period with RK4, the controls held.
    Delays are whole periods. The scenario's ``controller.law`` picks the paper's law or a
    comparison law of :mod:`platoon_ros.core.baselines`. Links that may lose a control or deliver
    it later than theta (``links``: loss, faults, delays above theta) are emulated as the lockstep
    relays do, with each follower's degraded modes (:mod:`platoon_ros.core.network`); otherwise
    every follower has ``u_{k-1}(t - theta)`` in time and the string is computed vectorised.
continuous (:func:`simulate_continuous`)
    The paper's continuous-time closed loop, delay-free, integrated by scipy's adaptive LSODA
    solver: for very long runs and for checks at integration tolerance.
"""
from dataclasses import dataclass, field

import numpy as np

from platoon_ros.core.baselines import BaselineString
from platoon_ros.core.controller import local_control, string_controls
from platoon_ros.core.lane import MERGE
from platoon_ros.core.measurements import MeasurementHistory, history_control
from platoon_ros.core.network import LinkedString
from platoon_ros.core.plant import acceleration
from platoon_ros.core.world import World


@dataclass
class SimResult:
    """A simulated run. Time series are sampled every ``record_every`` control periods.

    ``t`` (s); ``y`` positions (m) and ``v`` speeds (m/s) of every vehicle, leader first;
    ``u`` commanded controls (m/s^2) of every vehicle; ``u_local`` the followers' local controls
    ``u_k^l`` (m/s^2; with a comparison law its desired acceleration ``a_k``); ``z_reg``, ``zv_reg``
    the regulated gap (m) and relative speed (m/s) each follower's law used (the readings
    themselves for the comparison laws). Statistics over every period: ``min_gaps_m`` (physical) and
    ``min_regulated_gaps_m`` (what the potential sees: at or below zero it is singular) per follower,
    ``max_abs_rel_speed_mps``, ``saturated`` per vehicle, ``collision`` with its time and follower.
    """

    mode: str
    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    u: np.ndarray
    u_local: np.ndarray
    z_reg: np.ndarray
    zv_reg: np.ndarray
    min_gaps_m: np.ndarray
    min_regulated_gaps_m: np.ndarray
    max_abs_rel_speed_mps: float
    saturated: np.ndarray
    collision: bool = False
    collision_time_s: float = float('nan')
    collision_follower: int = -1
    extra: dict = field(default_factory=dict)

    @property
    def gaps_m(self):
        """Physical gaps ``y_{k-1} - y_k`` (m) of followers 1..n at every sample; with lane events
        (platoon_ros.core.lane) the gap to the lane predecessor, NaN while outside the lane."""
        if 'lane_gaps_m' in self.extra:
            return self.extra['lane_gaps_m']
        return self.y[:, :-1] - self.y[:, 1:]

    @property
    def rel_speeds_mps(self):
        """Relative speeds ``v_{k-1} - v_k`` (m/s) of followers 1..n at every sample; with lane events
        to the lane predecessor, NaN while outside the lane."""
        if 'predecessors' in self.extra:
            pred = self.extra['predecessors']
            rows = np.arange(pred.shape[0])[:, None]
            return np.where(pred >= 0, self.v[rows, np.maximum(pred, 0)] - self.v[:, 1:], np.nan)
        return self.v[:, :-1] - self.v[:, 1:]


class SampledDataLoop:
    """One control period at a time of the sampled-data closed loop (the ROS graph's arithmetic).

    :meth:`controls` reads the sensors and computes every vehicle's control for the current
    period; :meth:`advance` steps the :class:`~platoon_ros.core.world.World` (the plant node's
    too) with them: the actuator limits, one period, the lane events.
    """

    def __init__(self, scenario):
        self.scenario = scenario
        self.world = World.from_scenario(scenario)
        self.own, self.predecessor = scenario.follower_models()
        m = scenario.delay_periods
        gaps, rel, speeds = self.world.readings()
        self._first_reading = (gaps, rel, speeds)
        self.history = MeasurementHistory(m, scenario.control_period_s, gaps, rel, speeds[1:], scenario.history)
        self._u_history = np.zeros((m + 1, scenario.n_vehicles))
        self._u_history[:, :-1] = history_control(self.predecessor, rel, speeds[1:], scenario.history)
        self.network = None
        if scenario.controller.law == 'paper' and (self.world.lane is not None
                                                   or not scenario.links.always_within(scenario.theta_s)):
            self.network = LinkedString(scenario)
        self.baseline = None
        if scenario.controller.law != 'paper':
            self.baseline = BaselineString(scenario.controller, scenario.model, m, scenario.control_period_s,
                                           scenario.history, rel, speeds[1:], scenario.initial_speeds_mps[0])

    @property
    def period(self):
        """Index of the current period."""
        return self.world.period

    @property
    def t_s(self):
        """Time of the current period (s)."""
        return self.world.t_s

    def controls(self):
        """Read the sensors and compute ``(u, u_local, z_reg, zv_reg)`` for the current period."""
        sc = self.scenario
        if self._first_reading is not None:
            gaps, rel, speeds = self._first_reading
            self._first_reading = None
        else:
            gaps, rel, speeds = self.world.readings()
        self.history.push(gaps, rel, speeds[1:])
        if self.baseline is not None:
            u, accel = self.baseline.controls(self.period, self.history, sc.leader.control(self.t_s), speeds[0])
            return u, accel, gaps, rel
        if self.network is not None:
            return self.network.controls(self.period, sc.leader.control(self.t_s), gaps, rel, speeds,
                                         self.world.lane)
        if sc.terms.delay_compensation:
            z, z_v = self.history.regulated()
        else:
            z, z_v = gaps, rel
        u_local = local_control(z, z_v, speeds[1:], self.own, self.predecessor, sc.gains, sc.terms)
        u_leader = sc.leader.control(self.t_s)
        m = sc.delay_periods
        if m == 0:
            u = string_controls(u_leader, u_local, None, sc.terms)
        else:
            # u_{k-1}(t - theta): the ring slot of period n - m; before t = theta the history control.
            delayed = self._u_history[(self.period - m) % (m + 1)][:-1]
            u = string_controls(u_leader, u_local, delayed, sc.terms)
            self._u_history[self.period % (m + 1)] = u
        return u, u_local, z, z_v

    def advance(self, u):
        """Step the world (platoon_ros.core.world.World.step: actuator limits, saturation, one period,
        lane events) with the controls ``u`` and retarget the followers the lane events reconfigure."""
        _, events = self.world.step(u)
        if events:
            self._retarget(events)

    def _retarget(self, events):
        """Retarget the followers whose predecessor the lane events of the new period change
        (platoon_ros.core.lane), and check that each starts with a positive regulated gap."""
        world, sc = self.world, self.scenario
        plant, n = world.plant, world.period
        for i, event, follower in events:
            k = event.vehicle
            if event.kind == MERGE:
                self.network.retarget(n, k, event.behind, f'merged behind vehicle {event.behind} at period {n}')
                self.network.retarget(n, follower, k, f'vehicle {k} merged ahead at period {n}')
                check = (k, follower)
            elif follower is not None:
                ahead = world.lane.predecessors()[follower - 1]
                self.network.retarget(n, follower, ahead, f'vehicle {k} left at period {n}: following vehicle {ahead}')
                check = (follower,)
            else:
                check = ()
            gaps = world.true_gaps_m
            for j in check:
                regulated = gaps[j - 1] - sc.theta_s * plant.v[j] if sc.delay_periods and sc.terms.delay_compensation \
                    else gaps[j - 1]
                if not regulated > 0.0:
                    raise ValueError(f'{sc.name}: events[{i}]: at {event.at_s:g} s vehicle {j} would start with a '
                                     f'regulated gap of {regulated:.6g} m, at or below the potential\'s singularity')


def simulate_sampled(scenario, record_every=1, progress=False):
    """Run the sampled-data closed loop for ``scenario.duration_s``; returns a :class:`SimResult`.

    :param record_every: keep every k-th period in the time series (statistics use every period).
    :param progress: show a progress bar (tqdm) on stderr.
    """
    loop = SampledDataLoop(scenario)
    n_periods = int(round(scenario.duration_s / scenario.control_period_s))
    n_rec = n_periods // record_every + 1
    nv, nf = scenario.n_vehicles, scenario.n_followers
    t = np.full(n_rec, np.nan)
    y, v, u_rec = (np.full((n_rec, nv), np.nan) for _ in range(3))
    ul_rec, z_rec, zv_rec = (np.full((n_rec, nf), np.nan) for _ in range(3))
    min_gaps = np.full(nf, np.inf)
    min_regulated = np.full(nf, np.inf)
    max_rel = np.zeros(nf)
    collision, collision_t, collision_k = False, float('nan'), -1
    bar = _progress(n_periods, progress, scenario.name)
    rec = 0
    # With lane events a vehicle outside the lane has NaN readings: the statistics skip them.
    world = loop.world
    lane = world.lane is not None
    minimum, maximum = (np.fmin, np.fmax) if lane else (np.minimum, np.maximum)
    lane_gaps = np.full((n_rec, nf), np.nan) if lane else None
    predecessors = np.full((n_rec, nf), -1, dtype=int) if lane else None
    for n in range(n_periods + 1):
        gaps, rel = world.true_gaps_m, world.true_rel_speeds_mps
        minimum(min_gaps, gaps, out=min_gaps)
        maximum(max_rel, np.abs(rel), out=max_rel)
        collided = world.collision is not None
        last = n == n_periods
        if collided or last or n % record_every == 0:
            u, u_local, z, z_v = loop.controls()
            t[rec], y[rec], v[rec] = world.t_s, world.plant.y, world.plant.v
            u_rec[rec], ul_rec[rec], z_rec[rec], zv_rec[rec] = u, u_local, z, z_v
            if lane:
                lane_gaps[rec], predecessors[rec] = gaps, world.lane.predecessors()
            rec += 1
        else:
            u, _, z, _ = loop.controls()
        minimum(min_regulated, z, out=min_regulated)
        if collided:
            collision, (collision_t, collision_k) = True, world.collision
            break
        if last:
            break
        loop.advance(u)
        if bar is not None and n % 1000 == 999:
            bar.update(1000)
    if bar is not None:
        bar.close()
    result = SimResult('sampled', t[:rec], y[:rec], v[:rec], u_rec[:rec], ul_rec[:rec], z_rec[:rec], zv_rec[:rec],
                       min_gaps, min_regulated, float(max_rel.max()), world.saturated, collision, collision_t,
                       collision_k)
    if loop.network is not None:
        result.extra['link_sources'] = loop.network.sources()
    if lane:
        result.extra['lane_gaps_m'], result.extra['predecessors'] = lane_gaps[:rec], predecessors[:rec]
        result.extra['modes'] = [(f.mode, f.mode_since, f.mode_reason, f.mode_changes) for f in loop.network.followers]
    return result


def continuous_rhs(scenario):
    """Right-hand side ``d[y, v]/dt`` of the delay-free continuous-time closed loop (eq. oursbis)."""
    own, predecessor = scenario.follower_models()
    nv = scenario.n_vehicles

    def controls(t, y, v):
        gaps, rel = y[:-1] - y[1:], v[:-1] - v[1:]
        u_local = local_control(gaps, rel, v[1:], own, predecessor, scenario.gains, scenario.terms)
        u = string_controls(scenario.leader.control(t), u_local, None, scenario.terms)
        return u, u_local

    def rhs(t, state):
        y, v = state[:nv], state[nv:]
        u, _ = controls(t, y, v)
        applied = np.clip(u, scenario.limits.u_min_mps2, scenario.limits.u_max_mps2)
        return np.concatenate((v, acceleration(v, applied, scenario.model, scenario.limits.allow_reverse)))

    return rhs, controls


def simulate_continuous(scenario, sample_period_s=None, rtol=1e-10, atol=1e-9, progress=False):
    """Integrate the delay-free continuous-time closed loop with scipy's LSODA (adaptive, stiff-aware).

    :param sample_period_s: spacing of the returned samples (s); the control period by default.
    :param rtol, atol: solver tolerances (relative, absolute in m and m/s).
    :param progress: show a progress bar (tqdm) on stderr.
    Raises ``ValueError`` for a scenario with theta > 0 or sensor noise (use the sampled-data mode).
    """
    from scipy.integrate import solve_ivp

    if scenario.theta_s > 0.0:
        raise ValueError(f'{scenario.name}: theta_s: the continuous mode is delay-free; got theta_s = '
                         f'{scenario.theta_s} s (use the sampled-data mode for delays)')
    if scenario.sensors.enabled:
        raise ValueError(f'{scenario.name}: sensors: the continuous mode has no sensor noise (use the '
                         f'sampled-data mode)')
    rhs, controls = continuous_rhs(scenario)
    nv = scenario.n_vehicles
    dt = sample_period_s or scenario.control_period_s
    n_samples = int(round(scenario.duration_s / dt)) + 1
    t_eval = np.linspace(0.0, (n_samples - 1) * dt, n_samples)

    def collision(t, state):
        return float(np.min(state[:nv - 1] - state[1:nv]))
    collision.terminal = True

    bar = _progress(n_samples, progress, scenario.name)
    state0 = np.concatenate((scenario.initial_positions_m(), scenario.initial_speeds_mps))
    chunks, t0, t_hit = [], 0.0, None
    # Integrate in chunks so the progress bar moves and memory stays bounded on very long runs.
    edges = np.linspace(0, n_samples - 1, min(n_samples, 200) + 1).astype(int)
    for a, b in zip(edges[:-1], edges[1:]):
        grid = t_eval[a:b + 1] if not chunks else t_eval[a + 1:b + 1]
        sol = solve_ivp(rhs, (t0, t_eval[b]), state0, method='LSODA', t_eval=grid, rtol=rtol, atol=atol,
                        events=collision)
        if sol.status < 0:
            raise RuntimeError(f'{scenario.name}: the continuous integration failed: {sol.message}')
        chunks.append(sol.y.T)
        state0, t0 = sol.y[:, -1], t_eval[b]
        if bar is not None:
            bar.update(b - a)
        if sol.status == 1:
            t_hit = float(sol.t_events[0][0])
            chunks.append(sol.y_events[0])
            break
    if bar is not None:
        bar.close()
    states = np.vstack(chunks)
    t = t_eval[:states.shape[0]].copy()
    if t_hit is not None:
        t[-1] = t_hit
    y, v = states[:, :nv], states[:, nv:]
    u = np.empty_like(y)
    u_local = np.empty((y.shape[0], nv - 1))
    for i in range(y.shape[0]):
        u[i], u_local[i] = controls(t[i], y[i], v[i])
    gaps = y[:, :-1] - y[:, 1:]
    rel = v[:, :-1] - v[:, 1:]
    saturated = np.any((u < scenario.limits.u_min_mps2) | (u > scenario.limits.u_max_mps2), axis=0)
    result = SimResult('continuous', t, y, v, u, u_local, gaps.copy(), rel.copy(), gaps.min(axis=0),
                       gaps.min(axis=0), float(np.max(np.abs(rel))), saturated)
    if t_hit is not None:
        result.collision, result.collision_time_s = True, t_hit
        result.collision_follower = int(np.argmin(gaps[-1])) + 1
    return result


def _progress(total, enabled, name):
    if not enabled:
        return None
    from tqdm import tqdm
    return tqdm(total=total, desc=name, unit='period', leave=False, mininterval=0.5)


def result_from_truth(scenario, t, y, v, u, saturated, collision=False, collision_time_s=float('nan'),
                      collision_follower=-1, mode='graph'):
    """A :class:`SimResult` from a ground-truth log (the plant node's, or a recorded bag's).

    ``t`` (s) every control period; ``y``, ``v``, ``u`` (commanded) every vehicle. The regulated
    measurements are computed from their definition, eq. (z-delayed) with the scenario's history
    convention before t = theta, and ``u_local`` as ``u_k - u_{k-1}(t - theta)``.
    """
    t, y, v, u = (np.asarray(a, dtype=float) for a in (t, y, v, u))
    m = scenario.delay_periods
    gaps, rel = y[:, :-1] - y[:, 1:], v[:, :-1] - v[:, 1:]
    if m == 0:
        y_prev, v_prev, u_prev = y[:, :-1], v[:, :-1], u[:, :-1]
    else:
        moving = scenario.history == 'moving'
        tau = t[:m, None] - scenario.theta_s  # sample times before 0 that the first m periods look at
        v_hist = np.broadcast_to(v[0, :-1], (m, y.shape[1] - 1))
        y_hist = y[0, :-1] + (v_hist * tau if moving else np.zeros_like(v_hist))
        _, predecessor = scenario.follower_models()
        u_hist = np.broadcast_to(history_control(predecessor, rel[0], v[0, 1:], scenario.history), v_hist.shape)
        y_prev = np.vstack((y_hist, y[:-m, :-1]))[:len(t)]
        v_prev = np.vstack((v_hist, v[:-m, :-1]))[:len(t)]
        u_prev = np.vstack((u_hist, u[:-m, :-1]))[:len(t)]
    if m > 0 and scenario.terms.delay_compensation:
        z_reg, zv_reg = y_prev - y[:, 1:], v_prev - v[:, 1:]
    else:
        z_reg, zv_reg = gaps, rel
    u_local = u[:, 1:] - u_prev if scenario.terms.feedforward else u[:, 1:].copy()
    return SimResult(mode, t, y, v, u, u_local, z_reg, zv_reg, gaps.min(axis=0), z_reg.min(axis=0),
                     float(np.max(np.abs(rel))), np.asarray(saturated, dtype=bool), bool(collision),
                     float(collision_time_s), int(collision_follower))

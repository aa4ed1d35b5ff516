"""
Offline simulation of a whole string in one process: the oracle the distributed run must match.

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
from dataclasses import dataclass, field, replace

import numpy as np
from platoon_ros.core.baselines import BaselineString
from platoon_ros.core.controller import local_control, string_controls
from platoon_ros.core.lane import MERGE, predecessor_schedules
from platoon_ros.core.measurements import history_control, MeasurementHistory
from platoon_ros.core.network import LinkedString
from platoon_ros.core.plant import acceleration
from platoon_ros.core.vehicle_model import VehicleModel
from platoon_ros.core.world import World


@dataclass
class SimResult:
    """
    A run's ground truth and every quantity its summary is computed from.

    A run's ground truth and every quantity its summary is computed from
    (:func:`result_from_truth`).

    Time series, one row per kept sample: ``t`` (s); ``y`` positions (m), ``v`` speeds (m/s) and
    ``u`` commanded controls (m/s^2, before the actuator limits; not applied at the run's last
    sample nor while a vehicle is outside the lane) of every vehicle, leader first; per follower
    1..n, to its lane predecessor ``predecessors`` (vehicle index, -1 while outside the lane, where
    the follower's entries are NaN): ``gaps_m`` the physical gap (m), ``rel_speeds_mps`` the
    relative speed (m/s), ``z_reg``, ``zv_reg`` the regulated gap (m) and relative speed (m/s) and
    ``u_local`` the local control ``u_k^l`` (m/s^2). Statistics over every period of the run:
    ``min_gaps_m`` (physical) and ``min_regulated_gaps_m`` (what the potential sees: at or below
    zero it is singular) per follower, ``max_abs_rel_speed_mps``, ``saturated`` per vehicle,
    ``collision`` with its time and follower. ``extra``: what only the offline simulator knows
    (link sources, follower modes) and, with the own-sensor check on, each follower's detections
    (``detections``) and its check's residual and threshold of every period (``residuals``, a
    :class:`~platoon_ros.core.detector.Residuals`: every period of the run, not thinned by
    ``record_every``).
    """

    mode: str
    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    u: np.ndarray
    gaps_m: np.ndarray
    rel_speeds_mps: np.ndarray
    predecessors: np.ndarray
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

    #: The per-sample fields (thinned by :meth:`every_nth`).
    SERIES = ('t', 'y', 'v', 'u', 'gaps_m', 'rel_speeds_mps', 'predecessors', 'u_local', 'z_reg',
              'zv_reg')

    def every_nth(self, n):
        """
        Return this result with its time series at samples 0, n, 2n.

        ... and the last (statistics unchanged).
        """
        if n == 1:
            return self
        rows = kept_rows(len(self.t), n)
        return replace(self, **{name: getattr(self, name)[rows] for name in self.SERIES})


def check_record_every(every):
    """Raise ValueError if ``every`` (``record_every``: keep every k-th row) is not an int >= 1."""
    if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f'record_every: expected an integer >= 1, got {every!r}')


def kept_rows(count, every):
    """
    Return the indices of the rows a series of ``count`` rows keeps, keeping every ``every``-th.

    0, every, 2 every, ... and the last.

    :raises ValueError: if ``every`` is not an integer >= 1 (:func:`check_record_every`).
    """
    check_record_every(every)
    return np.unique(np.append(np.arange(0, count, every), count - 1))


class SampledDataLoop:
    """
    One control period at a time of the sampled-data closed loop (the ROS graph's arithmetic).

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
        self.history = MeasurementHistory(m, scenario.control_period_s, gaps, rel, speeds[1:],
                                          scenario.history)
        self._u_history = np.zeros((m + 1, scenario.n_vehicles))
        self._u_history[:, :-1] = history_control(self.predecessor, rel, speeds[1:],
                                                  scenario.history)
        self.network = None
        if scenario.controller.law == 'paper' and (
                self.world.lane is not None or not scenario.links.always_within(scenario.theta_s)
                or scenario.attacks or scenario.options.detector):
            self.network = LinkedString(scenario)
        self.baseline = None
        if scenario.controller.law != 'paper':
            self.baseline = BaselineString(scenario.controller, scenario.model, m,
                                           scenario.control_period_s, scenario.history, rel,
                                           speeds[1:], scenario.initial_speeds_mps[0])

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
            u, accel = self.baseline.controls(self.period, self.history,
                                              sc.leader.control(self.t_s), speeds[0])
            return u, accel, gaps, rel
        if self.network is not None:
            return self.network.controls(self.period, sc.leader.control(self.t_s), gaps, rel,
                                         speeds, self.world.lane)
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
            # u_{k-1}(t - theta): the ring slot of period n - m; before t = theta the history
            # control.
            delayed = self._u_history[(self.period - m) % (m + 1)][:-1]
            u = string_controls(u_leader, u_local, delayed, sc.terms)
            self._u_history[self.period % (m + 1)] = u
        return u, u_local, z, z_v

    def advance(self, u):
        """
        Step the world with the controls ``u`` and retarget the followers.

        Step the world (platoon_ros.core.world.World.step: actuator limits, saturation, one period,
        lane events) with the controls ``u`` and retarget the followers the lane events
        reconfigure.
        """
        _, events = self.world.step(u)
        if events:
            self._retarget(events)

    def _retarget(self, events):
        """
        Retarget the followers whose predecessor the lane events change.

        Retarget the followers whose predecessor the lane events of the new period change
        (platoon_ros.core.lane), and check that each starts with a positive regulated gap.
        """
        world, sc = self.world, self.scenario
        plant, n = world.plant, world.period
        for i, event, follower in events:
            k = event.vehicle
            if event.kind == MERGE:
                self.network.retarget(n, k, event.behind,
                                      f'merged behind vehicle {event.behind} at period {n}')
                self.network.retarget(n, follower, k, f'vehicle {k} merged ahead at period {n}')
                check = (k, follower)
            elif follower is not None:
                ahead = world.lane.predecessors()[follower - 1]
                self.network.retarget(
                    n, follower, ahead,
                    f'vehicle {k} left at period {n}: following vehicle {ahead}')
                check = (follower,)
            else:
                check = ()
            gaps = world.true_gaps_m
            for j in check:
                regulated = gaps[j - 1] - sc.theta_s * plant.v[j] \
                    if sc.delay_periods and sc.terms.delay_compensation else gaps[j - 1]
                if not regulated > 0.0:
                    raise ValueError(
                        f'{sc.name}: events[{i}]: at {event.at_s:g} s vehicle {j} would start '
                        f"with a regulated gap of {regulated:.6g} m, at or below the potential's "
                        'singularity'
                    )


def simulate_sampled(scenario, record_every=1, progress=None):
    """
    Run the sampled-data closed loop for ``scenario.duration_s``; returns a :class:`SimResult`.

    The loop logs the ground truth of every period (t, y, v and the commanded u, as the plant node
    does) and stops at the end or at a collision; the result and every statistic are
    :func:`result_from_truth` of that log, as for a graph run.

    :param record_every: keep every k-th period in the time series (statistics use every period);
        an integer >= 1.
    :param progress: a progress bar (``update(n)``, ``total``) to count the periods on, or None.
    :raises ValueError: a bad ``record_every``, before anything is simulated.
    """
    check_record_every(record_every)
    loop = SampledDataLoop(scenario)
    n_periods = int(round(scenario.duration_s / scenario.control_period_s))
    y, v, u = (np.full((n_periods + 1, scenario.n_vehicles), np.nan) for _ in range(3))
    bar = _progress(progress, n_periods)
    world = loop.world
    for n in range(n_periods + 1):
        y[n], v[n] = world.plant.y, world.plant.v
        u[n] = loop.controls()[0]
        if n == n_periods or world.collision is not None:  # the end, or a collision
            break  # the last control is computed, not applied
        loop.advance(u[n])
        if bar is not None and n % 1000 == 999:
            bar.update(1000)
    rows = n + 1
    t = np.arange(rows) * scenario.control_period_s
    result = result_from_truth(scenario, t, y[:rows], v[:rows], u[:rows], mode='sampled',
                               keep_every=record_every)
    if loop.network is not None:
        result.extra['link_sources'] = loop.network.sources()
        result.extra['detections'] = loop.network.detections()
        if scenario.options.detector:
            result.extra['residuals'] = loop.network.residuals()
    if world.lane is not None:
        result.extra['modes'] = [(f.mode, f.mode_since, f.mode_reason, f.mode_changes)
                                 for f in loop.network.followers]
    return result


def continuous_rhs(scenario):
    """
    Return ``d[y, v]/dt`` of the delay-free continuous-time closed loop.

    Right-hand side ``d[y, v]/dt`` of the delay-free continuous-time closed loop (eq. oursbis).
    """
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
        applied = scenario.limits.clip(u)
        return np.concatenate(
            (v, acceleration(v, applied, scenario.model, scenario.limits.allow_reverse)))

    return rhs, controls


def simulate_continuous(scenario, sample_period_s=None, rtol=1e-10, atol=1e-9, progress=None):
    """
    Integrate the delay-free continuous-time closed loop with scipy's LSODA.

    Adaptive, stiff-aware. Raises ``ValueError`` for a scenario with theta > 0 or sensor noise (use
    the sampled-data mode).

    :param sample_period_s: spacing of the returned samples (s); the control period by default.
    :param rtol, atol: solver tolerances (relative, absolute in m and m/s).
    :param progress: a progress bar (``update(n)``, ``total``) to count the samples on, or None.
    """
    from scipy.integrate import solve_ivp

    if scenario.theta_s > 0.0:
        raise ValueError(
            f'{scenario.name}: theta_s: the continuous mode is delay-free; got theta_s = '
            f'{scenario.theta_s} s (use the sampled-data mode for delays)')
    if scenario.sensors.enabled:
        raise ValueError(
            f'{scenario.name}: sensors: the continuous mode has no sensor noise (use the '
            f'sampled-data mode)')
    rhs, controls = continuous_rhs(scenario)
    nv = scenario.n_vehicles
    dt = sample_period_s or scenario.control_period_s
    n_samples = int(round(scenario.duration_s / dt)) + 1
    t_eval = np.linspace(0.0, (n_samples - 1) * dt, n_samples)

    def collision(t, state):
        return float(np.min(state[:nv - 1] - state[1:nv]))
    collision.terminal = True

    bar = _progress(progress, n_samples)
    state0 = np.concatenate((scenario.initial_positions_m(), scenario.initial_speeds_mps))
    chunks, t0, t_hit = [], 0.0, None
    # Integrate in chunks so the progress bar moves and memory stays bounded on very long runs.
    edges = np.unique(np.linspace(0, n_samples - 1, min(n_samples, 200) + 1).astype(int))
    for a, b in zip(edges[:-1], edges[1:]):
        grid = t_eval[a:b + 1] if not chunks else t_eval[a + 1:b + 1]
        sol = solve_ivp(rhs, (t0, t_eval[b]), state0, method='LSODA', t_eval=grid, rtol=rtol,
                        atol=atol, events=collision)
        if sol.status < 0:
            raise RuntimeError(
                f'{scenario.name}: the continuous integration failed: {sol.message}')
        chunks.append(sol.y.T)
        state0, t0 = sol.y[:, -1], t_eval[b]
        if bar is not None:
            bar.update(b - a)
        if sol.status == 1:
            t_hit = float(sol.t_events[0][0])
            chunks.append(sol.y_events[0])
            break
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
    saturated = np.any(scenario.limits.saturated(u), axis=0)
    predecessors = np.broadcast_to(np.arange(nv - 1), gaps.shape)
    result = SimResult('continuous', t, y, v, u, gaps, rel, predecessors, u_local, gaps, rel,
                       gaps.min(axis=0), gaps.min(axis=0), float(np.max(np.abs(rel))), saturated)
    if t_hit is not None:
        result.collision, result.collision_time_s = True, t_hit
        result.collision_follower = int(np.argmin(gaps[-1])) + 1
    return result


def _progress(bar, total):
    """Return ``bar`` with its ``total`` set, or None."""
    if bar is not None:
        bar.total = total
    return bar


def result_from_truth(scenario, t, y, v, u, mode='graph', keep_every=1):
    """
    Return a :class:`SimResult` from a ground-truth log.

    The one computation behind every summary key of ``platoon sim``, ``platoon run`` and ``platoon
    report``.

    :param t: time (s) of every control period from 0, in order; the last row is the end of the run
        (the duration or a collision): its control is not applied and is ignored.
    :param y, v: positions (m) and speeds (m/s) of every vehicle at each row, leader first.
    :param u: the control each vehicle commanded at each row (m/s^2, before the actuator limits;
        NaN where there is none); ignored while the vehicle is outside the lane and at the last
        row.
    :param mode: the result's ``mode`` label.
    :param keep_every: keep every k-th row and the last in the result's time series (the statistics
        use every row).

    Follower k is paired with its lane predecessor p at each period n (the scenario's ``outside``
    and ``events`` replayed, platoon_ros.core.lane.predecessor_schedules), and everything of k is
    NaN while it is outside the lane. With theta = m periods, following p since period o:

    - gap ``y_p(n) - y_k(n)``, relative speed ``v_p(n) - v_k(n)``;
    - regulated gap and relative speed (eq. z-delayed, with delay compensation)
      ``y_p(n - m) - y_k(n)``, ``v_p(n - m) - v_k(n)``; before o the history convention at o: the
      scenario's ``history`` from o = 0, ``moving`` after a lane event (as ``Follower.retarget``);
      without delay compensation, and for the comparison laws (``controller.law`` not ``paper``:
      they regulate the physical gap), the gap and relative speed themselves;
    - local control ``u_k^l = u_k(n) - u_p(n - m)`` with the paper's feedforward term (before o the
      history control of eq. z-delayed), ``u_k(n)`` without it and for the comparison laws;
    - ``saturated``: vehicles whose command lay outside the actuator limits at a period they drove
      in the lane (the plant clipped it);
    - ``collision``: the first row with a gap at or below 0, its time and follower.
    """
    t, y, v, u = (np.asarray(a, dtype=float) for a in (t, y, v, u))
    rows, nf = len(t), scenario.n_followers
    schedules = predecessor_schedules(scenario.n_vehicles, scenario.outside, scenario.events)
    kept = kept_rows(rows, keep_every)
    series = {
        name: []
        for name in ('gaps_m', 'rel_speeds_mps', 'predecessors', 'u_local', 'z_reg', 'zv_reg')
    }
    min_gaps, min_regulated = np.full(nf, np.nan), np.full(nf, np.nan)
    max_rel, saturated, hit = np.nan, np.zeros(scenario.n_vehicles, dtype=bool), None
    # In blocks of rows, so that a long run's temporaries stay small.
    for a in range(0, rows, TRUTH_BLOCK_ROWS):
        b = min(rows, a + TRUTH_BLOCK_ROWS)
        block = _truth_block(scenario, schedules, y, v, u, a, b, rows)
        gaps = block['gaps_m']
        np.fmin(min_gaps, np.fmin.reduce(gaps, axis=0), out=min_gaps)
        np.fmin(min_regulated, np.fmin.reduce(block['z_reg'], axis=0), out=min_regulated)
        max_rel = np.fmax(max_rel, np.fmax.reduce(np.abs(block['rel_speeds_mps']), axis=None))
        saturated |= block['saturated']
        with np.errstate(invalid='ignore'):
            hits = np.flatnonzero(np.fmin.reduce(gaps, axis=1) <= 0.0)
        if hit is None and len(hits):
            hit = (a + hits[0], int(np.nanargmin(gaps[hits[0]])) + 1)
        rows_kept = kept[(kept >= a) & (kept < b)] - a
        for name, values in series.items():
            values.append(block[name][rows_kept])
    series = {name: np.concatenate(values) for name, values in series.items()}
    result = SimResult(mode, t[kept], y[kept], v[kept], u[kept], series['gaps_m'],
                       series['rel_speeds_mps'], series['predecessors'], series['u_local'],
                       series['z_reg'], series['zv_reg'], min_gaps, min_regulated, float(max_rel),
                       saturated)
    if hit is not None:
        result.collision, result.collision_time_s, result.collision_follower = True, float(
            t[hit[0]]), hit[1]
    return result


#: Rows of a ground-truth log that :func:`result_from_truth` computes at a time.
TRUTH_BLOCK_ROWS = 4096


def _truth_block(scenario, schedules, y, v, u, a, b, rows):
    """
    Return the per-row quantities of :func:`result_from_truth` for rows a..b-1.

    The per-row quantities of :func:`result_from_truth` for rows a..b-1 of a log of ``rows`` rows
    (``saturated``: per vehicle, whether a command in these rows lay outside the limits in the
    lane).
    """
    nf, m, dt = scenario.n_followers, scenario.delay_periods, scenario.control_period_s
    n = np.arange(a, b)[:, None]
    pred = np.full((b - a, nf), -1, dtype=int)
    origin = np.zeros((b - a, nf), dtype=int)
    for k, schedule in schedules.items():
        for start, p in schedule:
            pred[max(start - a, 0):, k - 1], origin[max(start - a, 0):, k - 1] = p, start
    inside = pred >= 0
    p = np.maximum(pred, 0)
    k = np.arange(1, nf + 1)[None, :]
    in_lane = np.hstack((np.ones((b - a, 1), dtype=bool), inside))
    in_lane[n[:, 0] == rows - 1] = False  # the last control is not applied
    applied = np.where(in_lane, u[a:b], np.nan)
    y_k, v_k = y[a:b, 1:], v[a:b, 1:]
    gaps = np.where(inside, y[n, p] - y_k, np.nan)
    rel = np.where(inside, v[n, p] - v_k, np.nan)
    # The predecessor m periods back (from o on p was k's predecessor, so in the lane: u_p(n - m)
    # was applied, but at the last row) ...
    back = n - m
    j = np.maximum(back, 0)
    y_delayed, v_delayed, u_delayed = y[j, p], v[j, p], u[j, p]
    # ... or, before it was followed (period o), the history convention at o: only in the rows that
    # look back before o.
    before = back < origin
    early = np.flatnonzero(before.any(axis=1))
    if len(early):
        o, q, kk, ahead = origin[early], p[early], np.broadcast_to(k,
                                                                   (len(early), nf)), before[early]
        moving = (o > 0) | (scenario.history == 'moving')
        y_o, v_o, v_ko = y[o, q], v[o, q], v[o, kk]
        tau_s = (back[early] - o) * dt
        predecessor = VehicleModel(scenario.model.gamma[q], scenario.model.drag[q])
        u_history = np.where(moving, history_control(predecessor, v_o - v_ko, v_ko, 'moving'),
                             history_control(predecessor, v_o - v_ko, v_ko, 'frozen'))
        y_delayed[early] = np.where(ahead, y_o + np.where(moving, v_o * tau_s, 0.0),
                                    y_delayed[early])
        v_delayed[early] = np.where(ahead, v_o, v_delayed[early])
        u_delayed[early] = np.where(ahead, u_history, u_delayed[early])
    paper = scenario.controller.law == 'paper'
    if paper and m > 0 and scenario.terms.delay_compensation:
        z_reg = np.where(inside, y_delayed - y_k, np.nan)
        zv_reg = np.where(inside, v_delayed - v_k, np.nan)
    else:
        z_reg, zv_reg = gaps, rel
    u_local = applied[:, 1:] - u_delayed if paper and scenario.terms.feedforward else applied[:,
                                                                                              1:]
    saturated = np.any(scenario.limits.saturated(applied), axis=0)
    return {
        'gaps_m': gaps,
        'rel_speeds_mps': rel,
        'predecessors': pred,
        'u_local': u_local,
        'z_reg': z_reg,
        'zv_reg': zv_reg,
        'saturated': saturated
    }

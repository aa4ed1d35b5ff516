"""
The physical world.

Every vehicle's nonlinear dynamics ``y' = v``, ``v' = f_k(v) + u`` integrated with a fixed-step
RK4, the control held over each control period (sampled data).

A real plant has actuator limits and does not reverse (NOTES.md): the applied input is clipped to
``[u_min, u_max]`` (m/s^2), and with ``allow_reverse`` off a vehicle that comes to a standstill
stays there while the net force pushes backwards (the brakes hold it).

Optional first-order actuation lag ``tau`` (s), Plexe's first-order engine model: the applied input
``u_act`` follows the (clipped) command, ``d u_act/dt = (u_cmd - u_act) / tau``. With the command
held over a step it is solved exactly, ``u_act(t) = u_cmd + (u_act(0) - u_cmd) * exp(-t/tau)``, and
RK4 evaluates that input at each stage's time. ``tau = 0`` is today's plant, arithmetic unchanged.
At t = 0 ``u_act`` is the input that holds each vehicle's initial speed, ``-f_k(v_k(0))``.
"""
from dataclasses import dataclass
import math

import numpy as np
from platoon_ros.core.fields import setting
from platoon_ros.core.vehicle_model import resistance, VehicleModel


@dataclass(frozen=True)
class ActuatorLimits:
    """
    Bounds of the applied control (m/s^2) and whether a vehicle may roll backwards.

    Validated on construction (ValueError naming the field): ``u_min_mps2 < u_max_mps2``.
    """

    u_min_mps2: float = setting(-1.0e3, 'lower actuator limit (m/s^2), less than u_max_mps2')
    u_max_mps2: float = setting(1.0e3, 'upper actuator limit (m/s^2)')
    allow_reverse: bool = setting(
        False, 'let a stopped vehicle roll backwards (without it a stopped vehicle stays '
        'stopped)')

    def __post_init__(self):
        if not self.u_min_mps2 < self.u_max_mps2:
            raise ValueError(f'u_min_mps2: expected less than u_max_mps2 = {self.u_max_mps2!r}, '
                             f'got {self.u_min_mps2!r}')

    def clip(self, u):
        """Return the commands ``u`` (m/s^2) clipped to the limits; NaN stays NaN."""
        return np.minimum(np.maximum(u, self.u_min_mps2), self.u_max_mps2)

    def saturated(self, u):
        """
        Per entry of ``u`` (m/s^2), whether the command lies outside the limits (False for NaN).

        The one saturation rule of the plant node, the offline simulator and every run summary.
        """
        with np.errstate(invalid='ignore'):
            return (u < self.u_min_mps2) | (u > self.u_max_mps2)


def acceleration(v, u, model, allow_reverse):
    """
    ``v' = f_k(v) + u`` (m/s^2).

    Without reverse, zero at standstill when it would be negative.
    """
    a = resistance(v, model) + u
    if allow_reverse:
        return a
    return np.where((v <= 0.0) & (a < 0.0), 0.0, a)


def _rk4(y, v, accel, dt_s):
    return _rk4_timed(y, v, accel, accel, accel, dt_s)


def _rk4_timed(y, v, accel_start, accel_mid, accel_end, dt_s):
    """RK4 of ``y' = v``, ``v' = a(t, v)`` with ``a`` given at the step's start, middle and end."""
    half = 0.5 * dt_s
    a1 = accel_start(v)
    v2 = v + half * a1
    a2 = accel_mid(v2)
    v3 = v + half * a2
    a3 = accel_mid(v3)
    v4 = v + dt_s * a3
    a4 = accel_end(v4)
    sixth = dt_s / 6.0
    return y + sixth * ((v + v4) + 2.0 * (v2 + v3)), v + sixth * ((a1 + a4) + 2.0 * (a2 + a3))


def rk4_step(y, v, u, model, dt_s, allow_reverse):
    """
    One RK4 step of length ``dt_s`` (s) with the input u held; returns new ``(y, v)`` (m, m/s).

    The acceleration is ``f_k(v) + u = (u - gamma*g) - drag*v*|v|`` with the held part computed
    once per step. Without reverse, a step that starts at or ends below standstill for any vehicle
    is taken again with the standstill rule of :func:`acceleration` in every stage and the speed
    floored at zero; otherwise the smooth model needs no such check.
    """
    held = u - model.rolling_mps2
    drag = model.drag
    y_next, v_next = _rk4(y, v, lambda w: held - drag * (w * np.abs(w)), dt_s)
    if allow_reverse or min(v.min(), v_next.min()) > 0.0:
        return y_next, v_next
    y_next, v_next = _rk4(y, v, lambda w: acceleration(w, u, model, False), dt_s)
    return y_next, np.maximum(v_next, 0.0)


def lagged_input(u_act, u_cmd, t_s, lag_s):
    """
    Return the applied input (m/s^2) after ``t_s`` seconds of the first-order lag.

    Applied input ``u_cmd + (u_act - u_cmd) * exp(-t/tau)`` (m/s^2) after ``t_s`` seconds of the
    first-order lag ``d u_act/dt = (u_cmd - u_act) / tau`` with ``u_cmd`` held.
    """
    return u_cmd + (u_act - u_cmd) * math.exp(-t_s / lag_s)


def rk4_step_lagged(y, v, u_act, u_cmd, model, dt_s, lag_s, allow_reverse):
    """
    One RK4 step (s) through the actuation lag ``lag_s`` (s > 0) with the command ``u_cmd`` held.

    The lag is solved exactly (:func:`lagged_input`) and RK4 evaluates the applied input at the
    stage times 0, dt/2 and dt; returns new ``(y, v, u_act)`` (m, m/s, m/s^2). Standstill as in
    :func:`rk4_step`.
    """
    inputs = [lagged_input(u_act, u_cmd, c * dt_s, lag_s) for c in (0.0, 0.5, 1.0)]
    drag = model.drag

    def smooth(u):
        held = u - model.rolling_mps2
        return lambda w: held - drag * (w * np.abs(w))
    y_next, v_next = _rk4_timed(y, v, *(smooth(u) for u in inputs), dt_s)
    if not (allow_reverse or min(v.min(), v_next.min()) > 0.0):
        y_next, v_next = _rk4_timed(
            y, v, *((lambda w, u=u: acceleration(w, u, model, False)) for u in inputs), dt_s)
        v_next = np.maximum(v_next, 0.0)
    return y_next, v_next, inputs[2]


class Plant:
    """
    State of every vehicle (positions y in m, speeds v in m/s).

    Advanced one period at a time.
    """

    def __init__(self, y0_m, v0_mps, model, limits, substeps=1, actuation_lag_s=0.0):
        """
        Create the plant.

        :param y0_m: initial positions (m), leader first.
        :param v0_mps: initial speeds (m/s).
        :param model: VehicleModel with one gamma and drag per vehicle.
        :param limits: ActuatorLimits.
        :param substeps: RK4 steps per control period (>= 1).
        :param actuation_lag_s: first-order actuation lag tau (s, >= 0; 0: none).
        """
        if not (math.isfinite(actuation_lag_s) and actuation_lag_s >= 0.0):
            raise ValueError(
                f'actuation_lag_s: expected a finite number >= 0, got {actuation_lag_s!r}')
        self.y = np.array(y0_m, dtype=float)
        self.v = np.array(v0_mps, dtype=float)
        self.model = model
        self.limits = limits
        self.substeps = int(substeps)
        self.actuation_lag_s = float(actuation_lag_s)
        self.u_act = self.cruise_controls()  # the actuators hold the initial speeds

    def cruise_controls(self):
        """Return the controls that hold every vehicle's current speed (m/s^2): ``-f_k(v_k)``."""
        return -resistance(self.v, self.model)

    def apply_limits(self, u):
        """
        Clip commanded controls to the actuator limits.

        Returns ``(u_applied, saturated_mask)``.
        """
        return self.limits.clip(u), self.limits.saturated(u)

    def step(self, u_applied, period_s, moving=None):
        """
        Advance every vehicle by one control period with the command ``u_applied`` held.

        Advance every vehicle by one control period (s) with the command ``u_applied`` held
        (through the actuation lag if there is one; without it ``u_act`` is not tracked).

        :param moving: mask of the vehicles to integrate (default all); the others (outside the
            lane, platoon_ros.core.lane) go on at constant speed, ``y += v * period``.
        """
        if moving is not None and not moving.all():
            inner = Plant(self.y[moving], self.v[moving], VehicleModel(self.model.gamma[moving],
                                                                       self.model.drag[moving]),
                          self.limits, self.substeps, self.actuation_lag_s)
            inner.u_act = self.u_act[moving]
            inner.step(u_applied[moving], period_s)
            self.y[~moving] += self.v[~moving] * period_s
            self.y[moving], self.v[moving], self.u_act[moving] = inner.y, inner.v, inner.u_act
            return
        dt = period_s / self.substeps
        if self.actuation_lag_s > 0.0:
            for _ in range(self.substeps):
                self.y, self.v, self.u_act = rk4_step_lagged(self.y, self.v, self.u_act, u_applied,
                                                             self.model, dt, self.actuation_lag_s,
                                                             self.limits.allow_reverse)
            return
        for _ in range(self.substeps):
            self.y, self.v = rk4_step(self.y, self.v, u_applied, self.model, dt,
                                      self.limits.allow_reverse)

    def gaps(self):
        """Physical gaps ``y_{k-1} - y_k`` of followers 1..n (m)."""
        return self.y[:-1] - self.y[1:]

    def rel_speeds(self):
        """Relative speeds ``v_{k-1} - v_k`` of followers 1..n (m/s)."""
        return self.v[:-1] - self.v[1:]

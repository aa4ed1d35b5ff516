"""
The regulated measurements of Section V, built from a follower's own readings.

With delay compensation a follower regulates eq. (z-delayed)

    z_k(t)   = y_{k-1}(t - theta) - y_k(t)
    z_k^v(t) = v_{k-1}(t - theta) - v_k(t)

which it measures on board through eq. (z-delayed-equiv-bis):

    z_k(t)   = gap(t - theta) - integral_{t-theta}^{t} v_k
    z_k^v(t) = rel_speed(t - theta) - v_k(t) + v_k(t - theta)

from buffers of its LIDAR gap (m), relative speed (m/s) and speedometer (m/s) readings over the
last ``theta`` seconds. Time is counted in whole control periods: ``theta = delay_periods *
period``. The speed integral is the trapezoid rule over the readings.

History before t = 0 (Proposition 5 takes every state constant on (-theta, 0]):

``frozen``
    Positions stand still on (-theta, 0]: the buffers hold the t = 0 readings and the past
    contributes no displacement, so the initial regulated gap is the initial gap; the
    predecessor's past control is zero, as eq. (ours-del) states.
``moving``
    The past moves at the initial speeds: the buffers hold the t = 0 readings and the past
    contributes ``v_k(0) * theta`` of displacement; the initial regulated gap is
    ``gap(0) - theta * v_k(0)`` (zero, on the potential's singularity, for 2 m gaps at 10 m/s and
    theta = 0.2 s: such a scenario is refused). The predecessor's past control is the one that
    held its speed, ``-f_{k-1}(v_{k-1}(0))``, so a string started at equilibrium stays there.
"""
import numpy as np

from platoon_ros.core.vehicle_model import resistance

HISTORY_CONVENTIONS = ('frozen', 'moving')


def initial_regulated_gap(gap0_m, speed0_mps, theta_s, history):
    """Regulated gap ``y_{k-1}(-theta) - y_k(0)`` (m) under a history convention."""
    if history == 'frozen':
        return np.asarray(gap0_m, dtype=float)
    return np.asarray(gap0_m, dtype=float) - theta_s * np.asarray(speed0_mps, dtype=float)


def history_control(predecessor, gap_rate0_mps, speed0_mps, history):
    """
    Return the predecessor's control ``u_{k-1}(t)`` (m/s^2) for t in (-theta, 0].

    The predecessor's control ``u_{k-1}(t)`` (m/s^2) for t in (-theta, 0] under a convention.

    :param predecessor: VehicleModel of vehicle k-1 (``f_{k-1}``).
    :param gap_rate0_mps: the follower's relative-speed reading at t = 0 (m/s).
    :param speed0_mps: the follower's speed reading at t = 0 (m/s); with the relative speed it
        gives the predecessor's speed ``v_{k-1}(0)`` from on-board readings only.
    """
    if history == 'frozen':
        return np.zeros_like(np.asarray(speed0_mps, dtype=float))
    return -resistance(speed0_mps + gap_rate0_mps, predecessor)


class MeasurementHistory:
    """
    Ring buffers of one or more followers' readings over the last theta (eq. z-delayed-equiv-bis).

    Readings are pushed once per control period, in order; :meth:`regulated` then returns the
    regulated gap (m) and relative speed (m/s) for the latest period. Works elementwise on arrays
    of any shape (one entry per follower), so the offline simulator and a vehicle node run the
    same arithmetic.
    """

    def __init__(self, delay_periods, period_s, gap0_m, rel_speed0_mps, speed0_mps,
                 history='frozen'):
        """
        Create the measurement history.

        :param delay_periods: theta in control periods (>= 0).
        :param period_s: control period (s).
        :param gap0_m: gap readings at t = 0 (m).
        :param rel_speed0_mps: relative-speed readings at t = 0 (m/s).
        :param speed0_mps: speed readings at t = 0 (m/s).
        :param history: ``frozen`` or ``moving`` (module docstring).
        """
        if history not in HISTORY_CONVENTIONS:
            raise ValueError(f'history: expected one of {HISTORY_CONVENTIONS}, got {history!r}')
        self._m = int(delay_periods)
        self._period_s = float(period_s)
        size = self._m + 1
        speed0 = np.asarray(speed0_mps, dtype=float)
        self._gap = np.broadcast_to(np.asarray(gap0_m, dtype=float), (size,) + speed0.shape).copy()
        self._rel_speed = np.broadcast_to(np.asarray(rel_speed0_mps, dtype=float),
                                          self._gap.shape).copy()
        self._speed = np.broadcast_to(speed0, self._gap.shape).copy()
        past_step_m = speed0 * self._period_s if history == 'moving' else np.zeros_like(speed0)
        self._displacement = np.broadcast_to(past_step_m, self._gap.shape).copy()
        self._window_m = past_step_m * self._m
        self._past_step_m = past_step_m
        self._last_speed = speed0
        self._count = 0

    @property
    def count(self):
        """Return number of readings pushed so far."""
        return self._count

    def push(self, gap_m, rel_speed_mps, speed_mps):
        """Store the readings of the next control period (the first push is t = 0)."""
        slot = self._count % (self._m + 1)
        self._gap[slot] = gap_m
        self._rel_speed[slot] = rel_speed_mps
        self._speed[slot] = speed_mps
        self._count += 1
        if self._m == 0:
            return  # without delay the readings are used as they are
        speed = self._speed[slot]
        if self._count == 1:
            step_m = self._past_step_m
        else:
            step_m = 0.5 * (self._last_speed + speed) * self._period_s
        # The window (t - theta, t] holds the m most recent displacement steps.
        oldest = self._displacement[self._count % (self._m + 1)]
        self._window_m = (self._window_m - oldest) + step_m
        self._displacement[slot] = step_m
        self._last_speed = speed.copy()

    def regulated(self):
        """
        Regulated ``(z, z_v)`` (m, m/s) for the latest pushed period, eq. (z-delayed-equiv-bis).

        With theta = 0 these are the latest readings themselves.
        """
        if self._count == 0:
            raise RuntimeError('MeasurementHistory.regulated() before any push()')
        latest = (self._count - 1) % (self._m + 1)
        if self._m == 0:
            return self._gap[latest].copy(), self._rel_speed[latest].copy()
        delayed = self._count % (self._m + 1)
        z = self._gap[delayed] - self._window_m
        z_v = (self._rel_speed[delayed] - self._speed[latest]) + self._speed[delayed]
        return z, z_v

    def delayed(self):
        """
        Return the readings ``(gap, rel_speed, speed)`` of period ``n - m``.

        The readings ``(gap, rel_speed, speed)`` (m, m/s, m/s) of period ``n - m`` for the latest
        pushed period n: the t = 0 readings while ``n < m``, the latest ones when theta = 0.
        """
        if self._count == 0:
            raise RuntimeError('MeasurementHistory.delayed() before any push()')
        delayed = self._count % (self._m + 1)
        return self._gap[delayed].copy(), self._rel_speed[delayed].copy(
        ), self._speed[delayed].copy()

    def latest(self):
        """Return the latest readings ``(gap, rel_speed, speed)`` (m, m/s, m/s)."""
        latest = (self._count - 1) % (self._m + 1)
        return self._gap[latest].copy(), self._rel_speed[latest].copy(), self._speed[latest].copy()

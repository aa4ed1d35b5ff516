"""
A check of the predecessor's control ``u_{k-1}`` against what the follower's own sensors see.

The paper's law feeds ``u_{k-1}`` forward unchecked; a forged value moves the follower directly
(platoon_ros.core.attack). The follower can check it: its speedometer and its LIDAR's relative
speed give the predecessor's speed, ``v_hat_{k-1}(n) = v_k(n) + (v_{k-1} - v_k)(n)``, and the
predecessor's model (its ``/vehicle_{k-1}/model``) says what speed the control of period j leads
to one period later. The *increment residual* of period j is what the predecessor did minus what
its control says it did::

    d_j = v_hat(j + 1) - Phi(v_hat(j), u_j)      (m/s)

where ``Phi`` is one RK4 step of ``v' = u - gamma*g - drag*v*|v|`` over the control period dt,
the plant's own integration with the control held. The *windowed innovation* is its mean over the
increments S of the latest W periods (``detector_window_s``) whose control was received and whose
two speed estimates are in, as an acceleration::

    r = sum_{j in S} d_j / (|S| * dt)            (m/s^2)

Noise model and threshold. The readings carry independent zero-mean Gaussian noise per period
(platoon_ros.core.sensors), so ``v_hat`` has noise of std ``sigma_v = sqrt(speed_std^2 +
rel_speed_std^2)`` (:func:`detector_speed_std`; the scenario derives ``detector_speed_std_mps``
from its ``sensors`` unless given). Linearised, the noise e_i of ``v_hat(i)`` enters ``r`` as
``sum_i c_i e_i / (|S| dt)`` with ``c_i = [i - 1 in S] - rho_i [i in S]`` and ``rho_i =
exp(-2*drag*v_hat(i)*dt)`` the sensitivity of one step of the drag dynamics to its initial
speed (0 for a step at standstill, where the plant floors the speed); contiguous increments
telescope, so a window of R runs of received controls has ``sum c_i^2`` of about 2R. Hence
``std(r) = sigma_v * sqrt(sum c_i^2) / (|S| dt)``, computed every period from the window actually
used (losses included), and the alarm is::

    |r| > z * std(r) + floor

with ``z = detector_z`` (6 by default: a Gaussian false-alarm probability of 2e-9 per period)
and ``floor = detector_floor_mps2``, the model error that remains without noise (the predecessor's
integration substeps, float rounding); it is the same for every scenario. A window needs at least
half of its W increments to decide.

The delay. The law uses ``u_{k-1}`` of period ``n - m`` (``m = theta / dt``) at period n; the
speed it causes, ``v_hat(n - m + 1)``, is already measured when ``m >= 1``, so with theta of at
least a period the follower checks a control *before* it uses it. With theta = 0 a control is
checked one period after its use. Either way a forged value is seen as soon as the predecessor's
response to the true one differs from the response to the forged one by more than the threshold;
what the sensors cannot see is a forged value that the true motion also explains (a replay or a
freeze while the predecessor cruises: harmless as long as it lasts).

Assumptions: the predecessor applies the control it sends (no actuation lag, no saturation by its
actuator limits), its plant does not reverse (the standstill rule of platoon_ros.core.plant, which
the step above follows; every scenario of config/scenarios has ``limits.allow_reverse: false``),
its model is the one it announced, and the reading noise is as configured. A vehicle whose
actuator saturates or that has an actuation lag violates them; its follower should run without the
detector (``detector: false``, the default).

:class:`Detector` keeps the window with running sums: O(1) per period. :class:`ResidualLog` keeps
each follower's verdict of every period of a run, the trace its residual plot draws
(:class:`Residuals`).
"""
from array import array
from collections import deque
import math
from typing import NamedTuple

import numpy as np


def detector_speed_std(noise) -> float:
    """Std (m/s) of ``v_hat_{k-1} = speed + relative speed`` under SensorNoise ``noise``."""
    return math.hypot(noise.speed_std_mps, noise.rel_speed_std_mps)


class Verdict(NamedTuple):
    """
    The detector's statistic after a period.

    :param residual_mps2: the windowed innovation r (m/s^2); NaN while the window cannot decide.
    :param threshold_mps2: ``z * std(r) + floor`` (m/s^2); NaN as the residual.
    :param increments: how many increments the window holds.
    :param alarm: ``|r| > threshold`` on a window that can decide.
    """

    residual_mps2: float
    threshold_mps2: float
    increments: int
    alarm: bool


class Detector:
    """
    The windowed innovation of the module docstring, for one follower.

    :param predecessor: the predecessor's VehicleModel (scalar gamma, drag).
    :param period_s: control period dt (s).
    :param delay_periods: m = theta / dt: at period n the newest control in is that of n - m, so
        the window holds the increments j of ``(n - m - W, n - 1]``.
    :param window_s: W * dt, the window (s).
    :param z: threshold in standard deviations of r.
    :param floor_mps2: model-error floor of the threshold (m/s^2).
    :param speed_std_mps: std of the predecessor's speed estimate (m/s).
    """

    def __init__(self, predecessor, period_s, delay_periods, window_s, z, floor_mps2,
                 speed_std_mps):
        self.period_s = float(period_s)
        self.delay_periods = int(delay_periods)
        self.window = max(1, int(round(window_s / self.period_s)))
        self.z = float(z)
        self.floor_mps2 = float(floor_mps2)
        self.speed_std_mps = float(speed_std_mps)
        self.reset(predecessor)

    def reset(self, predecessor):
        """Forget everything: a new predecessor (of VehicleModel ``predecessor``) or a restart."""
        self._rolling = float(predecessor.rolling_mps2)
        self._drag = float(predecessor.drag)
        self._speeds: dict[int, float] = {}
        self._controls: dict[int, float] = {}
        self._increments: deque = deque()  # (j, d_j, rho_j), j ascending
        self._sum_d = 0.0       # sum of d_j over S (m/s)
        self._sum_rho2 = 0.0    # sum of rho_j^2 over S
        self._sum_linked = 0.0  # sum of rho_j over j in S with j - 1 in S
        self.verdict = Verdict(math.nan, math.nan, 0, False)

    def add_control(self, j, u):
        """Add the predecessor's control of period j (m/s^2), as received and about to be used."""
        self._controls[j] = float(u)
        if j in self._speeds and j + 1 in self._speeds:
            self._complete(j)

    def add_speed(self, n, speed_mps, rel_speed_mps):
        """Add period n's own speed and relative speed (m/s): the predecessor's speed estimate."""
        self._speeds[n] = float(speed_mps) + float(rel_speed_mps)
        if n - 1 in self._controls and n - 1 in self._speeds:
            self._complete(n - 1)

    def decide(self, n):
        """Return the :class:`Verdict` of period n, once its speed and control are in."""
        self._slide(n - self.delay_periods - self.window)
        self._forget_before(n - self.delay_periods - self.window - 1)
        self.verdict = self._decide()
        return self.verdict

    def _step(self, v, u):
        """
        One RK4 step (dt) of the predecessor's speed from ``v`` (m/s) with ``u`` held.

        With the plant's standstill rule (platoon_ros.core.plant.rk4_step without reverse): a step
        that starts at or ends below standstill is taken with no braking at rest, the speed
        floored at 0. Returns the speed and its sensitivity to ``v`` (``rho``; 0 at standstill).
        """
        held, drag, dt = u - self._rolling, self._drag, self.period_s

        def accel(w):
            a = held - drag * w * abs(w)
            return 0.0 if w <= 0.0 and a < 0.0 else a

        def rk4(smooth):
            a_of = (lambda w: held - drag * w * abs(w)) if smooth else accel
            a1 = a_of(v)
            v2 = v + 0.5 * dt * a1
            a2 = a_of(v2)
            v3 = v + 0.5 * dt * a2
            a3 = a_of(v3)
            v4 = v + dt * a3
            return v + dt / 6.0 * ((a1 + a_of(v4)) + 2.0 * (a2 + a3))

        v_next = rk4(True)
        if v > 0.0 and v_next > 0.0:
            return v_next, math.exp(-2.0 * drag * v * dt)
        return max(rk4(False), 0.0), 0.0

    def _complete(self, j):
        increments = self._increments
        if increments and j <= increments[-1][0]:
            return  # already in (a control and a speed both completing it)
        predicted, rho = self._step(self._speeds[j], self._controls[j])
        d = self._speeds[j + 1] - predicted
        if increments and increments[-1][0] == j - 1:
            self._sum_linked += rho
        increments.append((j, d, rho))
        self._sum_d += d
        self._sum_rho2 += rho * rho
        self._slide(j - self.window)

    def _slide(self, oldest):
        """Drop the increments of periods up to ``oldest`` from the window."""
        increments = self._increments
        while increments and increments[0][0] <= oldest:
            first, d0, rho0 = increments.popleft()
            self._sum_d -= d0
            self._sum_rho2 -= rho0 * rho0
            if increments and increments[0][0] == first + 1:
                self._sum_linked -= increments[0][2]

    def _decide(self):
        count = len(self._increments)
        if count < max(1, self.window // 2):
            return Verdict(math.nan, math.nan, count, False)
        scale = count * self.period_s
        residual = self._sum_d / scale
        coefficients = max(0.0, count + self._sum_rho2 - 2.0 * self._sum_linked)
        threshold = self.z * self.speed_std_mps * math.sqrt(coefficients) / scale \
            + self.floor_mps2
        return Verdict(residual, threshold, count, abs(residual) > threshold)

    def _forget_before(self, n):
        """Drop the speeds and controls of periods before n, now and then (none needs them)."""
        for store in (self._speeds, self._controls):
            if len(store) > 4 * (self.window + self.delay_periods + 1):
                for old in [p for p in store if p < n]:
                    del store[old]


class Residuals(NamedTuple):
    """
    The check's statistic of every period of a run: rows are periods 0, 1, ..., columns followers.

    :param residual_mps2: the windowed innovation r of each follower (m/s^2); NaN where its check
        did not decide (a window too short, the follower outside the lane, the check off).
    :param threshold_mps2: its threshold (m/s^2), NaN as the residual.
    """

    residual_mps2: np.ndarray
    threshold_mps2: np.ndarray


class ResidualLog:
    """
    Collects the :class:`Verdict` of each follower, period by period, into :class:`Residuals`.

    Two doubles per follower and period (a 100 s run at 10 ms: 160 kB per follower).

    :param followers: how many followers a row has.
    """

    def __init__(self, followers):
        self.followers = int(followers)
        self._residual = array('d')
        self._threshold = array('d')

    def add(self, verdicts):
        """Append the next period's row: one Verdict or None (did not decide) per follower."""
        for verdict in verdicts:
            self._residual.append(math.nan if verdict is None else verdict.residual_mps2)
            self._threshold.append(math.nan if verdict is None else verdict.threshold_mps2)

    def residuals(self):
        """Return the rows so far as :class:`Residuals` (periods x followers arrays)."""
        shape = (-1, self.followers)
        return Residuals(np.array(self._residual).reshape(shape),
                         np.array(self._threshold).reshape(shape))

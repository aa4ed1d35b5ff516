"""One follower's law over time, as a vehicle node runs it: readings and the predecessor's controls
arrive as messages, keyed by control period; the law is evaluated once per period, in order.

The arithmetic is the core's (:func:`~platoon_ros.core.controller.local_control`,
:class:`~platoon_ros.core.measurements.MeasurementHistory`), so a chain of vehicle nodes computes
exactly what the offline simulator computes for the whole string.

Missing predecessor control. The law needs ``u_{k-1}(t - theta)``, the predecessor's control of
period ``n - m`` (``m = theta / period``; with theta = 0 the same period). Before ``t = theta`` it
is the history control of :func:`~platoon_ros.core.measurements.history_control`. If the sample is
not there when the period must be computed (realtime: the next readings arrived first; the link
lost or delayed it beyond theta), the follower holds the newest predecessor control it has received
for an earlier period and counts the period as ``held``; with nothing received yet it uses the
history control. A later issue refines this policy (age limit, a communication-free fallback law).

Bad predecessor controls (the checks of :mod:`platoon_ros.core.inputs`): a non-finite value, a
stamp off the period grid, a period not newer than the last one used (``stale``; one that is late
but newer is kept, to be held), a second control for the
same period (``duplicate``) or one more than MAX_AHEAD_PERIODS ahead is rejected and counted; it
never reaches ``u_k``.
"""
import math

import numpy as np

from platoon_ros.core.controller import follower_control, local_control
from platoon_ros.core.inputs import MAX_AHEAD_PERIODS
from platoon_ros.core.measurements import MeasurementHistory, history_control

RECEIVED, HISTORY, HELD = 'received', 'history', 'held'


class Follower:
    """The law of follower k over successive control periods."""

    def __init__(self, own, gains, terms, delay_periods, period_s, history):
        """
        :param own: VehicleModel of this vehicle (gamma, drag).
        :param gains: FollowerGains (beta, sigma, potential_c).
        :param terms: ControlTerms.
        :param delay_periods: theta in control periods.
        :param period_s: control period (s).
        :param history: ``frozen`` or ``moving`` (platoon_ros.core.measurements).
        """
        self.own = own
        self.gains = gains
        self.terms = terms
        self.delay_periods = int(delay_periods)
        self.period_s = float(period_s)
        self.history = history
        self.predecessor = None
        self._readings = None
        self._history_u = None
        self._controls = {}
        self._held = None
        self.counts = {RECEIVED: 0, HISTORY: 0, HELD: 0, 'non_finite': 0, 'off_grid': 0, 'stale': 0,
                       'duplicate': 0, 'ahead': 0}
        self.next_period = 0
        self.last = {}

    def needed_period(self, n):
        """Period of the predecessor control that period n uses."""
        return n - self.delay_periods

    def add_predecessor_control(self, n, u):
        """Store the predecessor's control of period n (m/s^2; n None: a stamp off the period
        grid). Returns None if stored, else why it was rejected (counted in :attr:`counts`)."""
        if n is None:
            reason = 'off_grid'
        elif self._held is not None and n <= self._held[0]:
            reason = 'stale'
        elif n in self._controls:
            reason = 'duplicate'
        elif n > self.needed_period(self.next_period) + MAX_AHEAD_PERIODS:
            reason = 'ahead'
        elif not math.isfinite(u):
            reason = 'non_finite'
        else:
            self._controls[n] = u
            return None
        self.counts[reason] += 1
        return reason

    def has_predecessor_control(self, n):
        """True when period n can be computed without holding: the sample is in, or t < theta."""
        needed = self.needed_period(n)
        return needed < 0 or needed in self._controls

    def control(self, n, gap_m, rel_speed_mps, speed_mps):
        """Push period n's readings and return ``(u_k, u_local, z, z_v, source)`` (m/s^2, m/s^2, m,
        m/s, how ``u_{k-1}`` was obtained). Periods must come in order, each once."""
        if self.predecessor is None:
            raise RuntimeError('Follower.control() before the predecessor model is known')
        if self._readings is None:
            self._readings = MeasurementHistory(self.delay_periods, self.period_s, gap_m, rel_speed_mps, speed_mps,
                                                self.history)
            self._history_u = history_control(self.predecessor, rel_speed_mps, speed_mps, self.history)
        self._readings.push(gap_m, rel_speed_mps, speed_mps)
        if self.terms.delay_compensation:
            z, z_v = self._readings.regulated()
        else:
            z, z_v = np.float64(gap_m), np.float64(rel_speed_mps)
        u_local = local_control(z, z_v, speed_mps, self.own, self.predecessor, self.gains, self.terms)
        u_prev, source = self._predecessor_control(self.needed_period(n))
        u = follower_control(u_prev, u_local, self.terms)
        self.counts[source] += 1
        self.next_period = n + 1
        self.last = {'period': n, 'u': float(u), 'u_local': float(u_local), 'z': float(z), 'z_v': float(z_v),
                     'source': source}
        return u, u_local, z, z_v, source

    def _predecessor_control(self, needed):
        if needed < 0:
            return self._history_u, HISTORY
        for old in [p for p in self._controls if p < needed]:
            self._held = (old, self._controls.pop(old)) if self._held is None or old > self._held[0] else self._held
        if needed in self._controls:
            self._held = (needed, self._controls.pop(needed))
            return self._held[1], RECEIVED
        if self._held is not None:
            return self._held[1], HELD
        return self._history_u, HELD

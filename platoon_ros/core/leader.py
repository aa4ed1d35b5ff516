"""Leader input profiles: the engine torque ``w(t)`` (N m) of vehicle 0, turned into its control
``u_0 = (eta/R) * w`` (m/s^2) by the torque gain of eq. (daciaLucianB).

The paper's reference (Section VI) is three smoothed rectangular pulses of w between 15 and 30 N m;
their timing is not given, so the scenarios state it (config/scenarios, docs/experiments.md).
"""
import math
from dataclasses import dataclass

from platoon_ros.core.vehicle_model import torque_gain

PROFILES = ('constant', 'pulses', 'brake', 'sinusoid')


def smooth_step(x):
    """C^1 ramp from 0 (x <= 0) to 1 (x >= 1): ``(1 - cos(pi*x)) / 2`` in between."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * x))


@dataclass(frozen=True)
class LeaderProfile:
    """Torque profile of the leader. Fields used depend on ``kind``:

    constant
        ``torque_nm``.
    pulses
        ``low_nm`` between pulses, ``high_nm`` during them, ``pulses_s`` a tuple of
        ``(start_s, end_s)``, each edge a smooth ramp of ``ramp_s`` seconds starting at the edge.
    brake
        ``torque_nm`` until ``brake_at_s``, then a ramp of ``ramp_s`` to ``brake_torque_nm``.
    sinusoid
        ``torque_nm + amplitude_nm * sin(2*pi*frequency_hz*t)``.

    ``gear_ratio`` (eta, -) and ``wheel_radius_m`` (R, m) give the torque gain eta/R.
    """

    kind: str
    gear_ratio: float
    wheel_radius_m: float
    torque_nm: float = 0.0
    low_nm: float = 0.0
    high_nm: float = 0.0
    pulses_s: tuple = ()
    ramp_s: float = 1.0
    brake_at_s: float = 0.0
    brake_torque_nm: float = 0.0
    amplitude_nm: float = 0.0
    frequency_hz: float = 0.0

    @property
    def gain(self):
        """``eta / R`` (1/m): acceleration (m/s^2) per torque (N m)."""
        return torque_gain(self.gear_ratio, self.wheel_radius_m)

    def torque(self, t):
        """Engine torque w(t) (N m) at time ``t`` (s); scalar, called once per control period."""
        if self.kind == 'constant':
            return self.torque_nm
        if self.kind == 'pulses':
            level = 0.0
            for start, end in self.pulses_s:
                level = level + smooth_step((t - start) / self.ramp_s) - smooth_step((t - end) / self.ramp_s)
            return self.low_nm + (self.high_nm - self.low_nm) * level
        if self.kind == 'brake':
            ramp = smooth_step((t - self.brake_at_s) / self.ramp_s)
            return self.torque_nm + (self.brake_torque_nm - self.torque_nm) * ramp
        if self.kind == 'sinusoid':
            return self.torque_nm + self.amplitude_nm * math.sin(2.0 * math.pi * self.frequency_hz * t)
        raise ValueError(f'leader.profile: expected one of {PROFILES}, got {self.kind!r}')

    def control(self, t):
        """Leader control ``u_0(t) = gain * w(t)`` (m/s^2) at time ``t`` (s)."""
        return self.gain * self.torque(t)

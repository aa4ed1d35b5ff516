"""
Leader input profiles.

The engine torque ``w(t)`` (N m) of vehicle 0, turned into its control ``u_0 = (eta/R) * w``
(m/s^2) by the torque gain of eq. (daciaLucianB).

The paper's reference (Section VI) is three smoothed rectangular pulses of w between 15 and 30 N m;
their timing is not given, so the scenarios state it (config/scenarios, docs/experiments.md).
"""
from dataclasses import dataclass
import math

from platoon_ros.core.fields import setting
from platoon_ros.core.law import Control, LawStatus, LEADING, NO_LINK
from platoon_ros.core.vehicle_model import torque_gain

#: Each profile's own fields (the scenario's ``leader`` section states them; ``ramp_s`` may be left
#: out).
PROFILE_FIELDS = {
    'constant': ('torque_nm',),
    'pulses': ('low_nm', 'high_nm', 'pulses_s', 'ramp_s'),
    'brake': ('torque_nm', 'brake_at_s', 'brake_torque_nm', 'ramp_s'),
    'sinusoid': ('torque_nm', 'amplitude_nm', 'frequency_hz'),
}
PROFILES = tuple(PROFILE_FIELDS)


def smooth_step(x):
    """C^1 ramp from 0 (x <= 0) to 1 (x >= 1): ``(1 - cos(pi*x)) / 2`` in between."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return 0.5 * (1.0 - math.cos(math.pi * x))


@dataclass(frozen=True)
class LeaderProfile:
    """
    Torque profile of the leader.

    Torque profile of the leader (defaults: the paper's pulses,
    config/scenarios/paper_baseline.yaml, with 1 s edges). Fields used depend on ``kind``
    (:data:`PROFILE_FIELDS`):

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

    kind: str = setting('pulses', 'leader torque profile', choices=PROFILES, name='profile')
    gear_ratio: float = setting(1.8, 'gear ratio eta (-)', above=0.0)
    wheel_radius_m: float = setting(0.5, 'wheel radius R (m)', above=0.0)
    torque_nm: float = setting(15.0, 'constant, brake, sinusoid: the (initial, mean) torque (N m)')
    low_nm: float = setting(15.0, 'pulses: torque between the pulses (N m)')
    high_nm: float = setting(30.0, 'pulses: torque during a pulse (N m)')
    pulses_s: tuple = setting(((10.0, 20.0), (35.0, 45.0), (60.0, 70.0)),
                              'pulses: their [start, end] edges (s)', windows=True)
    ramp_s: float = setting(1.0, 'pulses, brake: length of each smooth edge (s)', above=0.0)
    brake_at_s: float = setting(10.0, 'brake: when the braking ramp starts (s)')
    brake_torque_nm: float = setting(-30.0, 'brake: the torque braked to (N m)')
    amplitude_nm: float = setting(5.0, 'sinusoid: amplitude (N m)')
    frequency_hz: float = setting(0.1, 'sinusoid: frequency (Hz)', above=0.0)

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
                level = level + smooth_step((t - start) / self.ramp_s) - smooth_step(
                    (t - end) / self.ramp_s)
            return self.low_nm + (self.high_nm - self.low_nm) * level
        if self.kind == 'brake':
            ramp = smooth_step((t - self.brake_at_s) / self.ramp_s)
            return self.torque_nm + (self.brake_torque_nm - self.torque_nm) * ramp
        if self.kind == 'sinusoid':
            return self.torque_nm + self.amplitude_nm * math.sin(
                2.0 * math.pi * self.frequency_hz * t)
        raise ValueError(f'leader.profile: expected one of {PROFILES}, got {self.kind!r}')

    def control(self, t):
        """Leader control ``u_0(t) = gain * w(t)`` (m/s^2) at time ``t`` (s)."""
        return self.gain * self.torque(t)


class Leader:
    """
    Vehicle 0's law (a :class:`~platoon_ros.core.law.VehicleLaw` of its own, not a follower's).

    The profile's control at each period's sample time; its speed reading only triggers the period.

    :param profile: LeaderProfile.
    :param period_s: control period (s).
    """

    READINGS = ('speed',)
    LINKS = ()
    MODELS = ()
    LANE_EVENTS = False
    mode = LEADING

    def __init__(self, profile, period_s):
        self.profile = profile
        self.period_s = float(period_s)

    def needed_period(self, n):
        """Return the leader needs no link sample: period n itself."""
        return n

    def add_sample(self, link, n, value):
        """Return the leader has no links: always an error."""
        raise ValueError(f'link: the leader has no links, got {link!r}')

    def missing(self, n):
        """Nothing: the leader waits for no link."""
        return ()

    def set_model(self, role, model):
        """Return the leader needs no other vehicle's model: always an error."""
        raise ValueError(f"role: the leader needs no other vehicle's model, got {role!r}")

    def refusal(self, model):
        """None: the leader follows nobody."""
        return None

    def models_known(self):
        """Return True: the leader needs no model."""
        return True

    def join_at(self, n):
        """Nothing to do: the profile depends on time only."""

    def control(self, n, speed_mps):
        """``u_0`` (m/s^2) of period n, at t = n * period."""
        u = self.profile.control(n * self.period_s)
        return Control(u, math.nan, math.nan, math.nan, math.nan, NO_LINK, LEADING)

    def status(self):
        """``leader, profile <kind>``."""
        return LawStatus(f'leader, profile {self.profile.kind}', 'the leader', (), {})

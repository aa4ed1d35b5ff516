"""
The comparison laws: ACC, Ploeg's CACC and the PATH CACC, on the paper's nonlinear vehicles.

Each law computes a desired acceleration ``a_k`` (m/s^2); on the plant ``v' = f_k(v) + u`` the
vehicle commands the feedback-linearising input ``u_k = a_k - f_k(v_k)`` with its own resistance
``f_k = -gamma_k*g - drag_k*v|v|`` (:func:`linearising_command`), so every law drives the same
vehicles as the paper's controller.

acc
    Constant time headway, no communication: Rajamani, *Vehicle Dynamics and Control*, 2nd ed.,
    eq. (6.18), as Plexe's ``MSCFModel_CC::_acc`` (michele-segata/plexe, SUMO): ``a = -(1/h)
    (eps_dot + lambda*delta)``, ``delta = -gap + r + h*v_k``, ``eps_dot = v_k - v_{k-1}``.
ploeg
    Ploeg et al., "Design and experimental evaluation of cooperative adaptive cruise control",
    ITSC 2011, as Plexe's ``_ploeg``: ``h du/dt = -u + kp*e + kd*e_dot + u_{k-1}(t - theta)``,
    ``e = gap - (r + h*v_k)``, ``e_dot = rel_speed - h*a_k``. ``u`` is a per-follower state (the
    desired acceleration), discretised exactly over the control period (zero-order hold,
    :func:`ploeg_update`). Plexe integrates it by forward Euler and uses the measured acceleration
    in ``e_dot``; here ``a_k`` is the state itself.
path
    Rajamani, eq. (7.39), Plexe's ``CACC``: ``a = alpha1*a_{k-1} + alpha2*a_0 + alpha3*eps_dot
    + alpha4*(v_k - v_0) + alpha5*eps``, ``eps = -gap + spacing``, with the alphas of
    :func:`path_alphas` (Plexe's ``recomputeParameters``).

Communicated quantity. Every vehicle transmits only its actuator command ``u_k`` (its ``control``
topic, as for the paper's law). A follower reconstructs its predecessor's acceleration
``a_{k-1}(t - theta) = u_{k-1}(t - theta) + f_{k-1}(v_{k-1}(t - theta))`` with the predecessor's
model and ``v_{k-1}(t - theta) = v_k(t - theta) + rel_speed_k(t - theta)`` from its own delayed
readings (:func:`reconstructed_acceleration`); PATH also needs the leader's ``u_0`` and speed
``v_0`` at ``t - theta`` (a leader-speed link), and ``a_0 = u_0 + f_0(v_0)``.

History before t = theta. Readings before t = 0 are the t = 0 readings; past commands are
:func:`~platoon_ros.core.measurements.history_control`: ``frozen`` (u = 0, so the reconstructed
``a_{k-1} = f_{k-1}(v_{k-1}(0))``, a deceleration) or ``moving`` (u = -f_{k-1}(v_{k-1}(0)), so
``a_{k-1} = 0``: a string started at its equilibrium stays there). The leader link's past is the
leader's initial speed with the same convention. Ploeg's state starts at 0 (steady motion).

:class:`AccFollower`, :class:`PloegFollower` and :class:`PathFollower` run one follower period by
period (a vehicle node, behind the interface of platoon_ros.core.law); :class:`BaselineString` runs
every follower of a string at once (the offline simulator). Both call the same element-wise
functions in the same order, so their controls agree to the bit.
"""
from dataclasses import dataclass, field
import math

import numpy as np
from platoon_ros.core.fields import setting
from platoon_ros.core.inputs import LinkSamples, REJECTIONS
from platoon_ros.core.law import (Control, COOPERATIVE, HELD, HISTORY, HOLDING, LawStatus, MODE_OF,
                                  NO_LINK, RECEIVED)
from platoon_ros.core.measurements import history_control, MeasurementHistory
from platoon_ros.core.vehicle_model import resistance, VehicleModel


@dataclass(frozen=True)
class AccGains:
    """
    ACC: time headway ``headway_s`` (h, s).

    ``lambda_per_s`` (lambda, 1/s; Plexe's default 0.1) and standstill distance ``standstill_m``
    (r, m; Plexe's 2 m).
    """

    headway_s: float = setting(1.2, 'ACC time headway h (s)', above=0.0)
    lambda_per_s: float = setting(0.1, 'ACC gain lambda (1/s)', above=0.0)
    standstill_m: float = setting(2.0, 'ACC standstill distance r (m)', minimum=0.0)


@dataclass(frozen=True)
class PloegGains:
    """
    Ploeg's CACC with Plexe's defaults.

    ``headway_s`` (h = 0.5 s), ``kp`` (0.2 1/s^2), ``kd`` (0.7 1/s), ``standstill_m`` (r = 2 m).
    """

    headway_s: float = setting(0.5, "Ploeg's time headway h (s)", above=0.0)
    kp: float = setting(0.2, "Ploeg's gain kp (1/s^2)", above=0.0)
    kd: float = setting(0.7, "Ploeg's gain kd (1/s)", above=0.0)
    standstill_m: float = setting(2.0, "Ploeg's standstill distance r (m)", minimum=0.0)


@dataclass(frozen=True)
class PathGains:
    """
    PATH CACC with Plexe's defaults.

    ``c1`` (0.5, -), ``xi`` (damping, 1, >= 1), ``omega_n`` (bandwidth, 0.2 rad/s) and the constant
    ``spacing_m`` (5 m).
    """

    c1: float = setting(0.5, 'PATH weight C1 of the leader (-)', minimum=0.0, maximum=1.0)
    xi: float = setting(1.0, 'PATH damping ratio xi (-)', minimum=1.0)
    omega_n: float = setting(0.2, 'PATH bandwidth omega_n (rad/s)', above=0.0)
    spacing_m: float = setting(5.0, 'PATH constant spacing (m)', above=0.0)


@dataclass(frozen=True)
class ControllerConfig:
    """Which law the followers run (``law``, one of :data:`LAWS`) and every baseline's gains."""

    law: str = 'paper'
    acc: AccGains = field(default_factory=AccGains)
    ploeg: PloegGains = field(default_factory=PloegGains)
    path: PathGains = field(default_factory=PathGains)


def desired_gap(config, speed_mps, equilibrium_gap_m):
    """
    Return the gap (m) each law regulates to at follower speed ``v_k`` (m/s).

    paper: the potential's minimum ``equilibrium_gap_m`` (a regulated gap, Section V); acc and
    ploeg: ``r + h*v_k``; path: the constant spacing.
    """
    speed = np.asarray(speed_mps, dtype=float)
    if config.law == 'paper':
        return np.full_like(speed, equilibrium_gap_m)
    if config.law == 'path':
        return np.full_like(speed, config.path.spacing_m)
    gains = config.acc if config.law == 'acc' else config.ploeg
    return gains.standstill_m + gains.headway_s * speed


def spacing_error(config, regulated_gap_m, speed_mps, equilibrium_gap_m):
    """
    Spacing error (m).

    The gap a law regulates (``SimResult.z_reg``: the regulated gap for the paper's law, the
    physical gap for the baselines) minus its :func:`desired_gap`.
    """
    return np.asarray(regulated_gap_m, dtype=float) - desired_gap(config, speed_mps,
                                                                  equilibrium_gap_m)


def linearising_command(accel_mps2, speed_mps, own):
    """``u_k = a_k - f_k(v_k)`` (m/s^2): the input that gives acceleration ``a_k`` on the plant."""
    return accel_mps2 - resistance(speed_mps, own)


def reconstructed_acceleration(u_mps2, speed_mps, model):
    """
    Return ``a = u + f(v)`` (m/s^2).

    A vehicle's acceleration from its command ``u`` and speed ``v`` (m/s) through its model ``f``
    (the predecessor's, or the leader's).
    """
    return u_mps2 + resistance(speed_mps, model)


def predecessor_speed(speed_mps, rel_speed_mps):
    """``v_{k-1} = v_k + rel_speed_k`` (m/s) from a follower's own readings."""
    return speed_mps + rel_speed_mps


def acc_acceleration(gap_m, rel_speed_mps, speed_mps, gains):
    """
    ACC desired acceleration (m/s^2), Rajamani eq. (6.18) / Plexe ``_acc``.

    ``-(1/h) * (eps_dot + lambda*delta)`` with ``delta = -gap + r + h*v_k`` (m) and ``eps_dot =
    -rel_speed = v_k - v_{k-1}`` (m/s).
    """
    delta = -gap_m + (gains.standstill_m + gains.headway_s * speed_mps)
    return -(-rel_speed_mps + gains.lambda_per_s * delta) / gains.headway_s


def ploeg_spacing_error(gap_m, speed_mps, gains):
    """``e = gap - (r + h*v_k)`` (m), Ploeg's spacing error."""
    return gap_m - (gains.standstill_m + gains.headway_s * speed_mps)


def ploeg_spacing_error_rate(rel_speed_mps, accel_mps2, gains):
    """
    Return ``e_dot = rel_speed - h*a_k`` (m/s), Ploeg's spacing-error rate.

    ``e_dot = rel_speed - h*a_k`` (m/s) with ``a_k`` the follower's desired acceleration state.
    """
    return rel_speed_mps - gains.headway_s * accel_mps2


def ploeg_drive(error_m, error_rate_mps, predecessor_accel_mps2, gains):
    """Return the input of Ploeg's filter, ``kp*e + kd*e_dot + u_{k-1}(t - theta)`` (m/s^2)."""
    return (gains.kp * error_m + gains.kd * error_rate_mps) + predecessor_accel_mps2


def ploeg_decay(gains, period_s):
    """``exp(-T/h)``: the zero-order-hold decay of Ploeg's filter over one period T (s)."""
    return math.exp(-period_s / gains.headway_s)


def ploeg_update(accel_mps2, drive_mps2, decay):
    """
    Exact zero-order-hold step of ``h du/dt = -u + drive``.

    ``u[n+1] = exp(-T/h)*u[n] + (1 - exp(-T/h))*drive[n]`` (m/s^2).
    """
    return decay * accel_mps2 + (1.0 - decay) * drive_mps2


def path_alphas(gains):
    """
    ``(alpha1, ..., alpha5)`` of the PATH CACC (Rajamani ch. 7, Plexe ``recomputeParameters``).

    ``1 - C1``, ``C1``, ``-(2 xi - C1 (xi + sqrt(xi^2 - 1))) omega_n``, ``-(xi + sqrt(xi^2 - 1))
    omega_n C1``, ``-omega_n^2``.
    """
    root = math.sqrt(gains.xi * gains.xi - 1.0)
    return (1.0 - gains.c1, gains.c1,
            -(2.0 * gains.xi - gains.c1 * (gains.xi + root)) * gains.omega_n,
            -(gains.xi + root) * gains.omega_n * gains.c1, -gains.omega_n * gains.omega_n)


def path_acceleration(gap_m, rel_speed_mps, speed_mps, predecessor_accel_mps2, leader_accel_mps2,
                      leader_speed_mps, gains, alphas):
    """
    PATH desired acceleration (m/s^2), Rajamani eq. (7.39) / Plexe ``_cacc``.

    ``alpha1*a_{k-1} + alpha2*a_0 + alpha3*eps_dot + alpha4*(v_k - v_0) + alpha5*eps`` with ``eps =
    -gap + spacing`` (m), ``eps_dot = v_k - v_{k-1} = -rel_speed`` (m/s); ``a_{k-1}``, ``a_0``,
    ``v_0`` at ``t - theta``.
    """
    a1, a2, a3, a4, a5 = alphas
    epsilon = -gap_m + gains.spacing_m
    return ((((a1 * predecessor_accel_mps2 + a2 * leader_accel_mps2) + a3 * (-rel_speed_mps))
             + a4 * (speed_mps - leader_speed_mps)) + a5 * epsilon)


class _LinkedFollower:
    r"""
    What the comparison laws share as :class:`~platoon_ros.core.law.VehicleLaw`\ s.

    Their links' samples, the history before t = theta, the readings' buffers and the diagnostics.

    Per period ``n``, in order: feed the samples of period ``n - m`` of each link of :attr:`LINKS`
    (:meth:`add_sample`), then call ``control`` with the period's own readings. With theta = 0 (m =
    0) those are the same period's messages, so the string is computed leader first, as for the
    paper's law. A missing sample is held at the newest one received (the history value if none).
    """

    READINGS = ('gap', 'rate', 'speed')
    LANE_EVENTS = False
    LAW = ''

    def __init__(self, own, delay_periods, period_s, history):
        """
        Create the linked follower.

        :param own: VehicleModel of this vehicle (``f_k``).
        :param delay_periods: theta in control periods (m >= 0).
        :param period_s: control period (s).
        :param history: ``frozen`` or ``moving`` (module docstring).
        """
        self.own = own
        self.delay_periods = int(delay_periods)
        self.period_s = float(period_s)
        self.history = history
        self.predecessor = None
        self.leader = None
        self.next_period = 0
        self.mode = COOPERATIVE
        self.counts = {RECEIVED: 0, HISTORY: 0, HELD: 0, **dict.fromkeys(REJECTIONS, 0)}
        self.leader_counts = {RECEIVED: 0, HISTORY: 0, HELD: 0, **dict.fromkeys(REJECTIONS, 0)}
        self._links = {
            'predecessor': LinkSamples(self.counts),
            'leader_control': LinkSamples(self.leader_counts),
            'leader_speed': LinkSamples(self.leader_counts)
        }
        self._readings = None
        self._history_u = None

    def join_at(self, n):
        """
        Start at period n of a run already going (a restarted node).

        The measurement history before the first reading is the ``moving`` convention, as for the
        paper's law.
        """
        self.next_period = n
        self.history = 'moving'

    def needed_period(self, n):
        """Period of the predecessor's (and leader's) samples that period n uses."""
        return n - self.delay_periods

    def add_sample(self, link, n, value):
        """
        Store the sample of period n that ``link`` brings.

        Store the sample of period n (None: a stamp off the grid) that ``link`` brings
        (``predecessor``: ``u_{k-1}``; ``leader_control``: ``u_0``, m/s^2; ``leader_speed``:
        ``v_0``, m/s). Returns None if stored, else why it was rejected (counted in :attr:`counts`,
        or in :attr:`leader_counts` for both leader links): the checks of
        :class:`~platoon_ros.core.inputs.LinkSamples`, as for the paper's law.
        """
        return self._links[link].add(n, value, self.needed_period(self.next_period))

    def missing(self, n):
        """Return the links of :attr:`LINKS` whose sample period n needs is not in."""
        needed = self.needed_period(n)
        return tuple(link for link in self.LINKS if not self._links[link].has(needed))

    def set_model(self, role, model):
        """Learn the VehicleModel of the ``predecessor`` or the ``leader``."""
        if role not in self.MODELS:
            raise ValueError(
                f'role: the {self.LAW} law needs the models of {self.MODELS}, got {role!r}')
        setattr(self, role, model)

    def refusal(self, model):
        """None: the comparison laws follow any predecessor."""
        return None

    def models_known(self):
        """Whether the models of :attr:`MODELS` are in."""
        return all(getattr(self, role) is not None for role in self.MODELS)

    def status(self):
        """Return ``controller <law>``, the counts of its links and their rejections."""
        values = {'controller': self.LAW}
        if 'predecessor' in self.LINKS:
            values.update({f'predecessor_{key}': value for key, value in self.counts.items()})
        if 'leader_control' in self.LINKS:
            values.update({f'leader_{key}': value for key, value in self.leader_counts.items()})
        rejected = sum(self.counts[key] + self.leader_counts[key] for key in REJECTIONS)
        problems = (f'rejected {rejected} link samples',) if rejected else ()
        reason = ('a link sample is missing: holding the newest' if self.mode == HOLDING
                  else 'the link samples are in')
        return LawStatus(f'controller {self.LAW}', reason, problems, values)

    def _take(self, link, needed, history_value):
        """
        Return the sample of ``link`` for period ``needed`` and how it was obtained.

        Before t = theta the history value, a missing one held at the newest earlier sample (the
        history value if none).
        """
        if needed < 0:
            return history_value, HISTORY
        samples = self._links[link]
        value = samples.take(needed)
        if value is not None:
            return value, RECEIVED
        return (history_value if samples.held is None else samples.held[1]), HELD

    def _push(self, gap_m, rel_speed_mps, speed_mps):
        """Push period n's readings; the first ones set the history before t = theta."""
        for role in self.MODELS:
            if getattr(self, role) is None:
                raise RuntimeError(
                    f'{type(self).__name__}.control() before the {role} model is known')
        if self._readings is None:
            self._readings = MeasurementHistory(self.delay_periods, self.period_s, gap_m,
                                                rel_speed_mps, speed_mps, self.history)
            self._history_u = history_control(self.predecessor, rel_speed_mps, speed_mps,
                                              self.history)
            self._start_history()
        self._readings.push(gap_m, rel_speed_mps, speed_mps)

    def _start_history(self):
        """
        Set what a law keeps of the history before t = theta.

        Set what a law keeps of the history before t = theta besides the predecessor's control.
        """

    def _predecessor_accel(self, needed):
        """
        Return ``a_{k-1}(t - theta)`` (m/s^2) and the source of the sample.

        ``a_{k-1}(t - theta)`` (m/s^2) from the predecessor link's sample of period ``needed``
        (counted) and the delayed readings; the source of the sample.
        """
        _, rel_d, speed_d = self._readings.delayed()
        u_pred, source = self._take('predecessor', needed, self._history_u)
        self.counts[source] += 1
        return reconstructed_acceleration(u_pred, predecessor_speed(speed_d, rel_d),
                                          self.predecessor), source

    def _control(self, n, u, gap_m, rel_speed_mps, accel, source, holding=False):
        """Period n's Control; the law is holding if the predecessor's sample or ``holding``."""
        self.next_period = n + 1
        self.mode = HOLDING if holding else MODE_OF[source]
        return Control(u, math.nan, gap_m, rel_speed_mps, accel, source, self.mode)


class AccFollower(_LinkedFollower):
    """ACC, no communication (module docstring): a :class:`~platoon_ros.core.law.VehicleLaw`."""

    LAW = 'acc'
    GAINS = AccGains
    LINKS = ()
    MODELS = ()

    def __init__(self, gains, own, delay_periods, period_s, history):
        """
        Create the acc follower.

        :param gains: AccGains; the other parameters as :class:`_LinkedFollower`'s.
        """
        super().__init__(own, delay_periods, period_s, history)
        self.gains = gains

    @classmethod
    def build(cls, config):
        """Return the law of a :class:`~platoon_ros.core.follower.LawConfig`."""
        return cls(config.controller.acc, config.own, config.delay_periods, config.period_s,
                   config.history)

    def control(self, n, gap_m, rel_speed_mps, speed_mps):
        """Period n's :class:`~platoon_ros.core.law.Control` from its readings (m, m/s, m/s)."""
        accel = acc_acceleration(gap_m, rel_speed_mps, speed_mps, self.gains)
        return self._control(n, linearising_command(accel, speed_mps, self.own), gap_m,
                             rel_speed_mps, accel, NO_LINK)


class PloegFollower(_LinkedFollower):
    """Ploeg's CACC (module docstring): a :class:`~platoon_ros.core.law.VehicleLaw`."""

    LAW = 'ploeg'
    GAINS = PloegGains
    LINKS = ('predecessor',)
    MODELS = ('predecessor',)

    def __init__(self, gains, own, delay_periods, period_s, history):
        """
        Create the ploeg follower.

        :param gains: PloegGains; the other parameters as :class:`_LinkedFollower`'s.
        """
        super().__init__(own, delay_periods, period_s, history)
        self.gains = gains
        self._decay = ploeg_decay(gains, self.period_s)
        self._accel = np.float64(0.0)

    @classmethod
    def build(cls, config):
        """Return the law of a :class:`~platoon_ros.core.follower.LawConfig`."""
        return cls(config.controller.ploeg, config.own, config.delay_periods, config.period_s,
                   config.history)

    def control(self, n, gap_m, rel_speed_mps, speed_mps):
        """
        Return period n's :class:`~platoon_ros.core.law.Control` (Ploeg's law).

        Period n's :class:`~platoon_ros.core.law.Control` from its readings (m, m/s, m/s) and the
        predecessor's command of period n - m; ``accel`` is the filter's state ``a_k``.
        """
        self._push(gap_m, rel_speed_mps, speed_mps)
        a_pred, source = self._predecessor_accel(self.needed_period(n))
        accel = self._accel
        gains = self.gains
        drive = ploeg_drive(ploeg_spacing_error(gap_m, speed_mps, gains),
                            ploeg_spacing_error_rate(rel_speed_mps, accel, gains), a_pred, gains)
        self._accel = ploeg_update(accel, drive, self._decay)
        return self._control(n, linearising_command(accel, speed_mps, self.own), gap_m,
                             rel_speed_mps, accel, source)


class PathFollower(_LinkedFollower):
    """
    The PATH CACC (module docstring).

    A :class:`~platoon_ros.core.law.VehicleLaw` that also hears the leader's command and speed.
    """

    LAW = 'path'
    GAINS = PathGains
    LINKS = ('predecessor', 'leader_control', 'leader_speed')
    MODELS = ('predecessor', 'leader')

    def __init__(self, gains, own, delay_periods, period_s, history, leader_speed0_mps,
                 leader=None):
        """
        Create the path follower.

        :param gains: PathGains; ``own`` to ``history`` as :class:`_LinkedFollower`'s.
        :param leader_speed0_mps: the leader's speed at t = 0 (m/s; the scenario's): the leader
            links' history before t = theta.
        :param leader: VehicleModel of the leader (``f_0``); may be set later (:meth:`set_model`:
            a vehicle node learns it from the leader's latched model), before the first period.
        """
        super().__init__(own, delay_periods, period_s, history)
        self.gains = gains
        self.leader = leader
        self.leader_speed0_mps = leader_speed0_mps
        self._alphas = path_alphas(gains)
        self._history_leader = None

    @classmethod
    def build(cls, config):
        """Return the law of a :class:`~platoon_ros.core.follower.LawConfig`."""
        return cls(config.controller.path, config.own, config.delay_periods, config.period_s,
                   config.history, config.leader_speed0_mps)

    def _start_history(self):
        v0 = self.leader_speed0_mps
        self._history_leader = (history_control(self.leader, 0.0, v0, self.history), v0)

    def control(self, n, gap_m, rel_speed_mps, speed_mps):
        """
        Return period n's :class:`~platoon_ros.core.law.Control` (the PATH law).

        Period n's :class:`~platoon_ros.core.law.Control` from its readings (m, m/s, m/s) and the
        predecessor's and leader's samples of period n - m; ``source`` is the predecessor link's.
        """
        self._push(gap_m, rel_speed_mps, speed_mps)
        needed = self.needed_period(n)
        a_pred, source = self._predecessor_accel(needed)
        u_lead, source_u = self._take('leader_control', needed, self._history_leader[0])
        v_lead, source_v = self._take('leader_speed', needed, self._history_leader[1])
        self.leader_counts[HELD if HELD in (source_u, source_v) else source_u] += 1
        a_lead = reconstructed_acceleration(u_lead, v_lead, self.leader)
        accel = path_acceleration(gap_m, rel_speed_mps, speed_mps, a_pred, a_lead, v_lead,
                                  self.gains, self._alphas)
        return self._control(n, linearising_command(accel, speed_mps, self.own), gap_m,
                             rel_speed_mps, accel, source, HELD in (source_u, source_v))


#: The comparison laws' classes by the name of ``controller.law``, and every law's name.
COMPARISON_LAWS = {cls.LAW: cls for cls in (AccFollower, PloegFollower, PathFollower)}
LAWS = ('paper', *COMPARISON_LAWS)
#: Each comparison law's gains dataclass (the ``controller`` section's mappings, ``<law>.<field>``
#: parameters).
GAIN_SECTIONS = {law: cls.GAINS for law, cls in COMPARISON_LAWS.items()}


class BaselineString:
    """
    Every follower's comparison law at once, period by period (the offline simulator's path).

    The arithmetic is that of :class:`AccFollower`, :class:`PloegFollower` and
    :class:`PathFollower`, element-wise over the followers; with theta = 0 the path law, which
    needs the predecessor's command of the same period, is evaluated follower after follower from
    the leader.
    """

    def __init__(self, config, model, delay_periods, period_s, history, rel_speed0_mps, speed0_mps,
                 leader_speed0_mps):
        """
        Create the baseline string.

        :param config: ControllerConfig with ``law`` acc, ploeg or path.
        :param model: VehicleModel of every vehicle (arrays, leader first).
        :param delay_periods: theta in control periods.
        :param period_s: control period (s).
        :param history: ``frozen`` or ``moving``.
        :param rel_speed0_mps, speed0_mps: the followers' relative-speed and speed readings at t =
            0.
        :param leader_speed0_mps: the leader's speed at t = 0 (the scenario's, m/s).
        """
        self.config = config
        self.law = config.law
        self.m = int(delay_periods)
        self.own = VehicleModel(model.gamma[1:], model.drag[1:])
        self.predecessor = VehicleModel(model.gamma[:-1], model.drag[:-1])
        self.leader = VehicleModel(model.gamma[0], model.drag[0])
        n_followers = len(model.gamma) - 1
        self._u_ring = np.zeros((self.m + 1, n_followers))
        self._u_ring[:] = history_control(self.predecessor, rel_speed0_mps, speed0_mps, history)
        self._leader_ring = np.zeros((self.m + 1, 2))
        self._leader_ring[:] = (history_control(self.leader, 0.0, leader_speed0_mps,
                                                history), leader_speed0_mps)
        if self.law == 'ploeg':
            self._decay = ploeg_decay(config.ploeg, period_s)
            self._accel = np.zeros(n_followers)
        if self.law == 'path':
            self._alphas = path_alphas(config.path)
            self._own_k = [VehicleModel(g, d) for g, d in zip(self.own.gamma, self.own.drag)]
            self._predecessor_k = [
                VehicleModel(g, d) for g, d in zip(self.predecessor.gamma, self.predecessor.drag)
            ]

    def controls(self, n, readings, u_leader, leader_speed_mps):
        """
        Commands ``[u_0, ..., u_n]`` and desired accelerations ``a_1..a_n`` (m/s^2) of period n.

        :param readings: the followers' MeasurementHistory with period n's readings pushed.
        :param u_leader: the leader's command of period n (m/s^2).
        :param leader_speed_mps: the leader's speed reading of period n (m/s).
        """
        gap, rel, speed = readings.latest()
        _, rel_d, speed_d = readings.delayed()
        slot = (n - self.m) % (self.m + 1)
        if self.law == 'acc':
            accel = acc_acceleration(gap, rel, speed, self.config.acc)
            u = np.concatenate(([u_leader], linearising_command(accel, speed, self.own)))
        elif self.law == 'ploeg':
            accel = self._accel
            u = np.concatenate(([u_leader], linearising_command(accel, speed, self.own)))
            u_pred = u[:-1] if self.m == 0 else self._u_ring[slot]
            a_pred = reconstructed_acceleration(u_pred, predecessor_speed(speed_d, rel_d),
                                                self.predecessor)
            gains = self.config.ploeg
            drive = ploeg_drive(ploeg_spacing_error(gap, speed, gains),
                                ploeg_spacing_error_rate(rel, accel, gains), a_pred, gains)
            self._accel = ploeg_update(accel, drive, self._decay)
        elif self.m == 0:
            u, accel = self._path_in_order(gap, rel, speed, rel_d, speed_d, u_leader,
                                           leader_speed_mps)
        else:
            u_lead, v_lead = self._leader_ring[slot]
            a_pred = reconstructed_acceleration(self._u_ring[slot],
                                                predecessor_speed(speed_d, rel_d),
                                                self.predecessor)
            a_lead = reconstructed_acceleration(u_lead, v_lead, self.leader)
            accel = path_acceleration(gap, rel, speed, a_pred, a_lead, v_lead, self.config.path,
                                      self._alphas)
            u = np.concatenate(([u_leader], linearising_command(accel, speed, self.own)))
        if self.m > 0:
            self._u_ring[n % (self.m + 1)] = u[:-1]
            self._leader_ring[n % (self.m + 1)] = (u_leader, leader_speed_mps)
        return u, accel

    def _path_in_order(self, gap, rel, speed, rel_d, speed_d, u_leader, leader_speed_mps):
        u = np.empty(len(gap) + 1)
        accel = np.empty(len(gap))
        u[0] = u_leader
        a_lead = reconstructed_acceleration(u[0], leader_speed_mps, self.leader)
        for k in range(len(gap)):
            a_pred = reconstructed_acceleration(u[k], predecessor_speed(speed_d[k], rel_d[k]),
                                                self._predecessor_k[k])
            accel[k] = path_acceleration(gap[k], rel[k], speed[k], a_pred, a_lead,
                                         leader_speed_mps, self.config.path, self._alphas)
            u[k + 1] = linearising_command(accel[k], speed[k], self._own_k[k])
        return u, accel

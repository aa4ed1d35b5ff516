"""
One follower's law over time, as a vehicle node runs it.

Readings and the predecessor's controls arrive as messages, keyed by control period; the law is
evaluated once per period, in order.

:class:`Follower` is the paper's law behind the interface of :mod:`platoon_ros.core.law`;
:data:`FOLLOWER_LAWS` is the table of every follower law by the name of ``controller.law`` (the
comparison laws are :mod:`platoon_ros.core.baselines`'), and :func:`follower_law` builds one from a
:class:`LawConfig`. :class:`FollowerOptions` declares the law's options besides its gains and terms
(:mod:`platoon_ros.core.fields`).

The arithmetic is the core's (:func:`~platoon_ros.core.controller.local_control`,
:class:`~platoon_ros.core.measurements.MeasurementHistory`), so a chain of vehicle nodes computes
exactly what the offline simulator computes for the whole string.

Missing predecessor control: the degraded modes. Period n needs ``u_{k-1}(t - theta)``, the
predecessor's control of period ``n - m`` (``m = theta / period``; with theta = 0 the same period).
Before ``t = theta`` it is the history control of
:func:`~platoon_ros.core.measurements.history_control`. When the sample is not there when period n
must be computed (lost, or delayed beyond theta: in lockstep the relay's watermark says it will not
come by then, in realtime the wait is over), the follower is in one of three modes, each counted
per period in :attr:`Follower.counts` and shown by :attr:`Follower.mode`:

``cooperative`` (sources ``received`` and ``history``)
    The law of the paper with the sample for ``t - theta``.
``holding`` (source ``held``)
    The sample is missing, and the newest one received for an earlier period is at most
    ``hold_limit_s`` older than the one needed: the law runs with that one instead. Before any
    control arrived, the history control stands for the predecessor's period -1.
``autonomous`` (source ``autonomous``)
    Nothing received, or what was received is older than ``hold_limit_s``: the follower drops the
    predecessor's control and applies :func:`~platoon_ros.core.controller.autonomous_control`,
    the local law on its own instantaneous readings with the potential's minimum moved
    ``fallback_margin_m`` further back (a larger safety margin; it needs no communication).

The follower returns to ``cooperative`` at the first period whose sample is there again.

The own-sensor check (``detector``, off by default; :mod:`platoon_ros.core.detector`): every period
the follower compares the received ``u_{k-1}`` with the predecessor's speed its own sensors see.
When the windowed residual goes beyond its threshold the predecessor's control is *distrusted*: a
detection is counted (:attr:`Follower.detections`), the follower drops the feed-forward and drives
on its own sensors with the autonomous law above (source ``autonomous``, the mode reason says the
residual), whatever the link delivers, until the residual has stayed below the threshold for
``detector_recovery_s``; then it returns to cooperative. The mode,
the period it began (:attr:`Follower.mode_since`), why (:attr:`Follower.mode_reason`) and the
number of changes (:attr:`Follower.mode_changes`) are kept for diagnostics.

Bad predecessor controls (the checks of :mod:`platoon_ros.core.inputs`): a non-finite value, a
stamp off the period grid, a period not newer than the last one used (``stale``; one that is late
but newer is kept, to be held), a second control for the same period (``duplicate``) or one more
than MAX_AHEAD_PERIODS ahead is rejected and counted; it never reaches ``u_k``.
"""
from dataclasses import dataclass
import math

import numpy as np
from platoon_ros.core.baselines import COMPARISON_LAWS, ControllerConfig
from platoon_ros.core.controller import (autonomous_control, autonomous_gains, ControlTerms,
                                         follower_control, FollowerGains, local_control)
from platoon_ros.core.detector import Detector
from platoon_ros.core.fields import setting
from platoon_ros.core.inputs import LinkSamples, REJECTIONS
from platoon_ros.core.law import (AUTONOMOUS, Control, COOPERATIVE, HELD, HISTORY, HOLDING,
                                  LawStatus, MODE_OF, RECEIVED)
from platoon_ros.core.measurements import history_control, MeasurementHistory
from platoon_ros.core.vehicle_model import lipschitz_constant, VehicleModel


@dataclass(frozen=True)
class FollowerOptions:
    """The paper's law besides its gains and terms: Theorem 1's check and the degraded modes."""

    v_max_mps: float = setting(
        60.0, 'speed bound of the Lipschitz-like condition alpha_k = 2*drag_k*v_max (m/s)',
        above=0.0)
    allow_beta_below_alpha: bool = setting(
        False, 'run even if beta_k <= alpha_{k-1} (Theorem 1 does not hold)')
    hold_limit_s: float = setting(
        0.1, 'oldest a held predecessor control may be, relative to the one needed, '
        'before the autonomous law takes over (s)', minimum=0.0)
    fallback_margin_m: float = setting(
        5.0, 'how much larger the gap the autonomous law keeps is than the '
        'cooperative equilibrium (m)', minimum=0.0)
    detector: bool = setting(
        False, "check u_(k-1) against the predecessor's motion the own sensors see, and drive "
        'autonomously while it fails (platoon_ros.core.detector)')
    detector_window_s: float = setting(0.5, "the own-sensor check's window (s)", above=0.0)
    detector_z: float = setting(
        6.0, "the check's threshold in standard deviations of the residual's sensor noise",
        above=0.0)
    detector_floor_mps2: float = setting(
        0.05, "what the check's threshold adds for the model's error without noise (m/s^2)",
        minimum=0.0)
    detector_recovery_s: float = setting(
        5.0, 'how long the residual must stay below the threshold before the follower trusts '
        'u_(k-1) again (s)', minimum=0.0)
    detector_speed_std_mps: float = setting(
        0.0, "std of the predecessor's speed estimate, own speed + relative speed (m/s); the "
        'scenario derives it from its sensors unless given', minimum=0.0)


def theorem_1_refusal(beta, predecessor, v_max_mps):
    """
    Return why a follower of gain ``beta`` must not follow ``predecessor``, or None.

    Why a follower of gain ``beta`` (1/s) must not follow a predecessor of VehicleModel
    ``predecessor``: ``beta <= alpha_{k-1} = 2*drag_{k-1}*v_max`` (Theorem 1), or None.
    """
    alpha = lipschitz_constant(predecessor.drag, v_max_mps)
    if beta > alpha:
        return None
    return (
        f'beta = {beta:g} <= alpha_(k-1) = 2*drag*v_max = {alpha:.4g} of the predecessor; Theorem '
        '1 needs '
        f'beta_k > alpha_(k-1)')


class Follower:
    """
    The paper's law of follower k over successive control periods.

    The paper's law of follower k over successive control periods (a
    :class:`~platoon_ros.core.law.VehicleLaw`).
    """

    READINGS = ('gap', 'rate', 'speed')
    LINKS = ('predecessor',)
    MODELS = ('predecessor',)
    LANE_EVENTS = True

    def __init__(self, own, gains, terms, delay_periods, period_s, history,
                 hold_limit_s=FollowerOptions.hold_limit_s,
                 fallback_margin_m=FollowerOptions.fallback_margin_m, v_max_mps=None,
                 detector=None):
        """
        Create the follower.

        :param own: VehicleModel of this vehicle (gamma, drag).
        :param gains: FollowerGains (beta, sigma, potential_c).
        :param terms: ControlTerms.
        :param delay_periods: theta in control periods.
        :param period_s: control period (s).
        :param history: ``frozen`` or ``moving`` (platoon_ros.core.measurements).
        :param hold_limit_s: oldest a held predecessor control may be, relative to the one needed
            (s).
        :param fallback_margin_m: how much larger the autonomous law's equilibrium gap is (m).
        :param v_max_mps: speed bound (m/s) of Theorem 1's check of a predecessor
            (:meth:`refusal`); None: no check.
        :param detector: FollowerOptions whose ``detector_*`` settings configure the own-sensor
            check (module docstring); None: no check.
        """
        self.own = own
        self.gains = gains
        self.terms = terms
        self.delay_periods = int(delay_periods)
        self.period_s = float(period_s)
        self.history = history
        self.hold_limit_periods = int(math.floor(hold_limit_s / self.period_s + 1e-9))
        self.fallback_gains = autonomous_gains(gains, fallback_margin_m)
        self.predecessor = None
        self._readings = None
        self._history_u = None
        self.counts = {
            RECEIVED: 0,
            HISTORY: 0,
            HELD: 0,
            AUTONOMOUS: 0,
            **dict.fromkeys(REJECTIONS, 0)
        }
        self._controls = LinkSamples(self.counts)
        self.next_period = 0
        self.origin_period = 0  # the predecessor's controls before it are the history control
        self.mode = COOPERATIVE
        self.mode_since = 0
        self.mode_reason = 'start'
        self.mode_changes = 0
        self.v_max_mps = v_max_mps
        self.last = None  # the Control of the last period computed
        self._last_period = None
        self.detector_options = detector
        self.detector = None  # built once the predecessor's model is known
        self.distrusted = False
        #: The own-sensor check's detections: ``(period, residual m/s^2, threshold m/s^2)``.
        self.detections = []
        self._low_periods = 0
        self._reason = None  # the mode reason the check gives this period, if any

    @classmethod
    def build(cls, config):
        """Return the law of a :class:`LawConfig`."""
        options = config.options
        return cls(config.own, config.gains, config.terms, config.delay_periods, config.period_s,
                   config.history, options.hold_limit_s, options.fallback_margin_m,
                   None if options.allow_beta_below_alpha else options.v_max_mps,
                   options if options.detector else None)

    def set_model(self, role, model):
        """Learn the predecessor's VehicleModel (the paper's law needs no other)."""
        if role != 'predecessor':
            raise ValueError(
                f"role: the paper's law needs only the predecessor's model, got {role!r}")
        self.predecessor = model

    def refusal(self, model):
        """
        Return Theorem 1's check of a predecessor of VehicleModel ``model``.

        Theorem 1's check of a predecessor of VehicleModel ``model`` (None without ``v_max_mps``).
        """
        if self.v_max_mps is None:
            return None
        reason = theorem_1_refusal(self.gains.beta, model, self.v_max_mps)
        return None if reason is None else f'{reason} (set allow_beta_below_alpha to run anyway)'

    def models_known(self):
        """Whether the predecessor's model is in."""
        return self.predecessor is not None

    def join_at(self, n):
        """
        Start at period n of a run already going (a restarted node).

        The measurement history before the first reading is the ``moving`` convention (constant
        speeds), whatever the configured one, since the string is not at rest at its t = 0.
        """
        self.next_period = n
        self.history = 'moving'
        self.mode_since, self.mode_reason = n, f'joined the running platoon at period {n}'

    def retarget(self, n, predecessor_model, reason=None):
        """
        Follow another predecessor from period n on (a lane event, platoon_ros.core.lane).

        The measurement history restarts from the first new reading with the ``moving`` convention
        (the regulated gaps would otherwise mix two predecessors), and the predecessor's controls
        for periods before n are the history control of that reading, ``-f_{k-1}(v_{k-1})``, as at
        the start of a run: the new predecessor sent its earlier controls to someone else. The
        predecessor link restarts empty; a control stamped before n is rejected as ``stale``.

        :param n: first period with the new predecessor.
        :param predecessor_model: VehicleModel of the new predecessor.
        :param reason: the mode reason to record (default: says the period).
        """
        self.predecessor = predecessor_model
        self.next_period = self.origin_period = int(n)
        self.history = 'moving'
        self._readings = None
        self._history_u = None
        self._controls = LinkSamples(self.counts)
        self.detector = None
        self.distrusted, self._low_periods = False, 0
        if self.mode != COOPERATIVE:
            self.mode_changes += 1
        self.mode = COOPERATIVE
        self.mode_since, self.mode_reason = n, reason or f'new predecessor from period {n}'

    def needed_period(self, n):
        """Period of the predecessor control that period n uses."""
        return n - self.delay_periods

    def add_predecessor_control(self, n, u):
        """
        Store the predecessor's control of period n (m/s^2; n None: a stamp off the period grid).

        Returns None if stored, else why it was rejected (counted in :attr:`counts`).
        """
        if n is not None and n < self.origin_period:
            self.counts['stale'] += 1
            return 'stale'
        return self._controls.add(n, u, self.needed_period(self.next_period))

    def add_sample(self, link, n, value):
        """
        Add a sample of the predecessor link (the law interface's name).

        :meth:`add_predecessor_control` under the name of the law interface (``link`` must be
        ``'predecessor'``, the paper's law's only link).
        """
        if link != 'predecessor':
            raise ValueError(f"link: the paper's law has only the predecessor link, got {link!r}")
        return self.add_predecessor_control(n, value)

    def has_predecessor_control(self, n):
        """
        Return True when period n can be computed cooperatively.

        The sample is in, or t < theta.
        """
        needed = self.needed_period(n)
        return needed < self.origin_period or self._controls.has(needed)

    def missing(self, n):
        """
        Return the links whose sample period n needs is not in.

        ``('predecessor',)`` or ``()``.
        """
        return () if self.has_predecessor_control(n) else ('predecessor',)

    def control(self, n, gap_m, rel_speed_mps, speed_mps):
        """
        Push period n's readings and return its :class:`~platoon_ros.core.law.Control`.

        Push period n's readings (m, m/s, m/s) and return its
        :class:`~platoon_ros.core.law.Control`: ``u_k``, ``u_local``, the regulated ``z``, ``z_v``,
        the source of ``u_{k-1}`` (received, history, held or autonomous) and the mode. Periods
        must come in order, each once; call it when the sample is in or known to be missing.
        """
        if self.predecessor is None:
            raise RuntimeError('Follower.control() before the predecessor model is known')
        if self._readings is None:
            self._readings = MeasurementHistory(self.delay_periods, self.period_s, gap_m,
                                                rel_speed_mps, speed_mps, self.history)
            self._history_u = history_control(self.predecessor, rel_speed_mps, speed_mps,
                                              self.history)
        self._readings.push(gap_m, rel_speed_mps, speed_mps)
        if self.terms.delay_compensation:
            z, z_v = self._readings.regulated()
        else:
            z, z_v = np.float64(gap_m), np.float64(rel_speed_mps)
        u_prev, source = self._predecessor_control(self.needed_period(n))
        if self.detector_options is not None:
            source = self._check(n, speed_mps, rel_speed_mps, u_prev, source)
        if source == AUTONOMOUS:
            z, z_v = np.float64(gap_m), np.float64(rel_speed_mps)
            u_local = autonomous_control(z, z_v, speed_mps, self.own, self.predecessor,
                                         self.fallback_gains, self.terms)
            u = u_local
        else:
            u_local = local_control(z, z_v, speed_mps, self.own, self.predecessor, self.gains,
                                    self.terms)
            u = follower_control(u_prev, u_local, self.terms)
        self.counts[source] += 1
        self._set_mode(n, source)
        self.next_period = n + 1
        self.last = Control(u, u_local, z, z_v, math.nan, source, self.mode)
        self._last_period = n
        return self.last

    def status(self):
        """
        Return the mode, since when and why.

        The predecessor link's counts and the last control.
        """
        problems = () if self.mode == COOPERATIVE else (
            f'since period {self.mode_since}: {self.mode_reason}', )
        values = {'controller': 'paper', 'mode': self.mode, 'mode_since_period': self.mode_since,
                  'mode_reason': self.mode_reason, 'mode_changes': self.mode_changes}
        values.update({f'predecessor_{key}': value for key, value in self.counts.items()})
        if self.detector_options is not None:
            verdict = self.detector.verdict if self.detector is not None else None
            values.update({
                'detector_distrusted': self.distrusted,
                'detector_detections': len(self.detections),
                'detector_residual_mps2': math.nan if verdict is None else verdict.residual_mps2,
                'detector_threshold_mps2': math.nan if verdict is None else
                verdict.threshold_mps2,
                'detector_last_detection_period': self.detections[-1][0] if self.detections
                else -1,
            })
        if self.last is not None:
            last = self.last
            values.update({
                'last_period': self._last_period,
                'last_u': float(last.u),
                'last_u_local': float(last.u_local),
                'last_z': float(last.z),
                'last_z_v': float(last.z_v),
                'last_source': last.source
            })
        return LawStatus(self.mode, self.mode_reason, problems, values)

    def _check(self, n, speed_mps, rel_speed_mps, u_prev, source):
        """
        Run the own-sensor check of period n; return the source to use.

        ``autonomous`` while ``u_{k-1}`` is distrusted (module docstring).
        """
        options = self.detector_options
        if self.detector is None:
            self.detector = Detector(self.predecessor, self.period_s, self.delay_periods,
                                     options.detector_window_s, options.detector_z,
                                     options.detector_floor_mps2, options.detector_speed_std_mps)
        detector = self.detector
        detector.add_speed(n, speed_mps, rel_speed_mps)
        if source == RECEIVED:
            detector.add_control(self.needed_period(n), u_prev)
        verdict = detector.decide(n)
        self._reason = None
        if verdict.alarm:
            self._low_periods = 0
            if not self.distrusted:
                self.distrusted = True
                self.detections.append((n, verdict.residual_mps2, verdict.threshold_mps2))
                self._reason = (f'u_(k-1) distrusted at period {n}: the own-sensor residual '
                                f'{verdict.residual_mps2:.4g} m/s^2 is beyond its threshold '
                                f'{verdict.threshold_mps2:.4g} m/s^2')
        elif self.distrusted:
            self._low_periods = self._low_periods + 1 if verdict.residual_mps2 == \
                verdict.residual_mps2 else 0  # NaN: the window cannot decide
            if self._low_periods * self.period_s >= options.detector_recovery_s - 1e-9:
                self.distrusted = False
                self._reason = (f'the own-sensor residual stayed below its threshold for '
                                f'{options.detector_recovery_s:g} s')
        if self.distrusted and source in (RECEIVED, HELD):
            return AUTONOMOUS
        return source

    def _predecessor_control(self, needed):
        if needed < self.origin_period:
            return self._history_u, HISTORY
        u = self._controls.take(needed)
        if u is not None:
            return u, RECEIVED
        # Before any control arrived, the history control stands for the predecessor's period -1.
        held = (self._controls.held if self._controls.held is not None
                else (self.origin_period - 1, self._history_u))
        if needed - held[0] <= self.hold_limit_periods:
            return held[1], HELD
        return None, AUTONOMOUS

    def _set_mode(self, n, source):
        mode = MODE_OF[source]
        if mode == self.mode:
            return
        needed = self.needed_period(n)
        held = self._controls.held
        if self._reason is not None and (mode == AUTONOMOUS) == self.distrusted:
            reason = self._reason
        elif self.distrusted:
            reason = self._reason or 'u_(k-1) distrusted by the own-sensor check'
        elif mode == COOPERATIVE:
            reason = f'the predecessor control of period {needed} is in'
        elif mode == HOLDING and held is None:
            reason = (f'no predecessor control received up to period {needed}: holding the '
                      'history control')
        elif mode == HOLDING:
            reason = (f'no predecessor control for period {needed}: holding that of period '
                      f'{held[0]}')
        elif held is None:
            reason = f'no predecessor control received up to period {needed}'
        else:
            reason = (
                f'no predecessor control for period {needed}; the newest, of period {held[0]}, is '
                'older '
                f'than the hold limit of {self.hold_limit_periods} periods')
        self.mode, self.mode_since, self.mode_reason = mode, n, reason
        self.mode_changes += 1


@dataclass(frozen=True)
class LawConfig:
    """
    Everything a follower's law, of any kind, is built from (:func:`follower_law`).

    :param own: VehicleModel of the follower.
    :param delay_periods: theta in control periods.
    :param period_s: control period (s).
    :param history: ``frozen`` or ``moving`` (platoon_ros.core.measurements).
    :param controller: ControllerConfig: the law and the comparison laws' gains.
    :param gains: FollowerGains of the paper's law (``beta`` this follower's).
    :param terms: ControlTerms of the paper's law.
    :param options: FollowerOptions of the paper's law.
    :param leader_speed0_mps: the leader's speed at t = 0 (m/s): the path leader links' history.
    """

    own: VehicleModel
    delay_periods: int
    period_s: float
    history: str
    controller: ControllerConfig = ControllerConfig()
    gains: FollowerGains = FollowerGains()
    terms: ControlTerms = ControlTerms()
    options: FollowerOptions = FollowerOptions()
    leader_speed0_mps: float = 10.0


#: Each follower law's class, by the name of ``controller.law`` (a VehicleLaw, built by ``build``).
FOLLOWER_LAWS = {'paper': Follower, **COMPARISON_LAWS}


def follower_law(config):
    """
    Return the law ``config.controller.law`` of one follower.

    Built from a :class:`LawConfig`.
    """
    return FOLLOWER_LAWS[config.controller.law].build(config)

"""
The interface every vehicle's law has, as a vehicle node runs it period by period.

A law takes, per control period n and in order, the period's own readings
(:attr:`VehicleLaw.READINGS`) and the samples its links bring (:meth:`VehicleLaw.add_sample`,
checked by :class:`platoon_ros.core.inputs.LinkSamples`), and gives a :class:`Control`;
:meth:`VehicleLaw.status` says how it is doing, for /diagnostics. One class per law: the paper's
(:class:`platoon_ros.core.follower.Follower`), the comparison laws
(:mod:`platoon_ros.core.baselines`: ``AccFollower``, ``PloegFollower``, ``PathFollower``) and the
leader (:class:`platoon_ros.core.leader.Leader`). :data:`platoon_ros.core.follower.FOLLOWER_LAWS`
is the table a node picks its follower law from.
"""
from typing import NamedTuple, Protocol

#: How a law obtained the predecessor's control ``u_{k-1}(t - theta)`` for a period
#: (Control.source).
RECEIVED, HISTORY, HELD, AUTONOMOUS = 'received', 'history', 'held', 'autonomous'
#: Control.source of a law that uses no link sample (the leader, ACC).
NO_LINK = 'no_link'
#: A follower's modes (Control.mode; platoon_ros.core.follower), and the leader's.
COOPERATIVE, HOLDING, LEADING = 'cooperative', 'holding', 'leading'
#: The mode each source belongs to.
MODE_OF = {RECEIVED: COOPERATIVE, HISTORY: COOPERATIVE, HELD: HOLDING, AUTONOMOUS: AUTONOMOUS,
           NO_LINK: COOPERATIVE}
#: The links a law may need (its vehicle node's relay outputs), and the models it may need.
LINKS = ('predecessor', 'leader_control', 'leader_speed')
MODELS = ('predecessor', 'leader')


class Control(NamedTuple):
    """
    What a law computes for one period; what does not apply to a law is NaN.

    :param u: the command ``u_k`` (m/s^2) the vehicle publishes.
    :param u_local: the paper's local component ``u_k^l`` (m/s^2); NaN for the other laws.
    :param z: the gap the law regulates (m): the paper's regulated (or instantaneous) gap, the
        comparison laws' gap reading; NaN for the leader.
    :param z_v: the relative speed the law regulates (m/s), as ``z``.
    :param accel: a comparison law's desired acceleration ``a_k`` (m/s^2); NaN for the paper's law
        and the leader.
    :param source: how ``u_{k-1}(t - theta)`` was obtained: received, history, held, autonomous,
        or no_link (the leader, ACC).
    :param mode: the law's mode after this period: cooperative, holding, autonomous, or leading.
    """

    u: float
    u_local: float
    z: float
    z_v: float
    accel: float
    source: str
    mode: str


class LawStatus(NamedTuple):
    """
    A law's state for /diagnostics.

    :param message: one line: the paper's mode, ``controller <law>``, ``leader, profile <kind>``.
    :param reason: why the law is in its mode (logged when the mode changes).
    :param problems: what is wrong, one phrase each (the status is WARN if any).
    :param values: key -> value of the status (counts per link, the mode, the last control...).
    """

    message: str
    reason: str
    problems: tuple
    values: dict


class VehicleLaw(Protocol):
    """One vehicle's law over successive control periods (module docstring)."""

    #: The readings a period needs, in the order :meth:`control` takes them (keys of
    #: platoon_ros.core.inputs.PeriodInputs: ``gap``, ``rate``, ``speed``).
    READINGS: tuple
    #: The links whose samples the law needs (names of :data:`LINKS`).
    LINKS: tuple
    #: The other vehicles' models the law needs before its first period (names of :data:`MODELS`).
    MODELS: tuple
    #: Whether the law can follow another predecessor during the run (lane events): it then has
    #: ``retarget(n, model, reason)``, as :meth:`platoon_ros.core.follower.Follower.retarget`.
    LANE_EVENTS: bool
    #: The mode it is in (Control.mode).
    mode: str

    def needed_period(self, n: int) -> int:
        """Return the period of the link samples that period n uses (``n - theta / period``)."""

    def add_sample(self, link: str, n, value: float):
        """
        Store ``link``'s sample of period n (None: a stamp off the period grid).

        None if stored, else why it was rejected (platoon_ros.core.inputs.REJECTIONS), counted for
        :meth:`status`.
        """

    def missing(self, n: int) -> tuple:
        """Return the links whose sample period n needs is not in."""

    def set_model(self, role: str, model) -> None:
        """Learn the VehicleModel of the ``predecessor`` or the ``leader``."""

    def refusal(self, model) -> str | None:
        """Why the law refuses to follow a predecessor of VehicleModel ``model``, or None."""

    def models_known(self) -> bool:
        """Whether every model of :attr:`MODELS` is in."""

    def join_at(self, n: int) -> None:
        """Start at period n of a run already going (a restarted node)."""

    def control(self, n: int, *readings: float) -> Control:
        """
        Period n's control from its readings (in :attr:`READINGS` order) and the link samples in.

        Periods come in order, each once, when :meth:`missing` is empty or the samples are known to
        be missing.
        """

    def status(self) -> LawStatus:
        """Return the law's state for /diagnostics."""

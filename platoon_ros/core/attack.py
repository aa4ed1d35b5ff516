"""
Attacks on the value of ``u_{k-1}`` a link carries: a compromised relay, or a forging insider.

The link models of :mod:`platoon_ros.core.delay` lose, delay, duplicate and reorder; an
:class:`Attack` changes the value of the predecessor's control (m/s^2) before the link's fate is
drawn, so that every copy carries the forged value. One :class:`Tamper` per link applies the
scenario's attacks on that link (``attacks:`` of a scenario, docs/scenarios.md); the delay relay
and the offline network emulation hold it inside their :class:`~platoon_ros.core.link.Link`, so
that a lockstep run forges exactly what the offline simulator forges.

Kinds (:data:`KINDS`), each active for link time t in ``[start_s, start_s + duration_s)`` (link
time: the message's stamp minus the stamp of the first message the link received, run time in a
run), with ``u`` the true control and ``t0 = start_s``:

``bias``      ``u + value`` (value in m/s^2)
``scale``     ``u * value`` (value a factor)
``ramp``      ``u + value * (t - t0)`` (value in m/s^3): the slow drift below any per-sample check
``replay``    the true control the link carried ``lag_s`` earlier (the newest at or before
              ``t - lag_s``): an earlier window played again
``freeze``    the last true control before ``t0`` (the first one the link carried if none)
``collision`` ``2*u(t0) - u + value``: the changes since ``t0`` reversed (brake reported as
              accelerate, and the reverse) plus a push of ``value`` m/s^2 towards the predecessor

With ``noise_std_mps2 > 0`` a zero-mean Gaussian (m/s^2) is added to every forged value, drawn
from the link's attack generator (seeded, :func:`attack_seed`), one draw per forged message in
stamp order; nothing is drawn otherwise. Where two attacks of a link overlap the first listed wins.
"""
import bisect
from collections import deque
from dataclasses import dataclass
import math

import numpy as np
from platoon_ros.core.fields import setting

KINDS = ('bias', 'scale', 'ramp', 'replay', 'freeze', 'collision')
#: Separator of attacks, then of fields, in the relay's ``attacks`` parameter (:func:`to_text`).
_ATTACK_SEPARATOR, _FIELD_SEPARATOR = ';', ','


@dataclass(frozen=True)
class Attack:
    """
    One attack on the link that carries ``u_{k-1}`` to follower ``link`` (module docstring).

    Validated on construction (ValueError naming the field).
    """

    kind: str = setting('bias', 'what the attack does to u_{k-1}', choices=KINDS)
    link: int = setting(1, 'the follower k whose incoming link u_{k-1} is attacked', minimum=1)
    start_s: float = setting(20.0, 'link time the attack starts (s)', minimum=0.0)
    duration_s: float = setting(10.0, 'how long it lasts (s)', above=0.0)
    value: float = setting(
        0.0, 'bias, collision: m/s^2 added; scale: the factor; ramp: the drift rate (m/s^3); '
        'unused by replay and freeze')
    lag_s: float = setting(5.0, 'replay: how much earlier the replayed window was sent (s)',
                           above=0.0)
    noise_std_mps2: float = setting(0.0, 'std of a seeded Gaussian added to each forged value '
                                    '(m/s^2)', minimum=0.0)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f'kind: expected one of {KINDS}, got {self.kind!r}')
        if isinstance(self.link, bool) or int(self.link) != self.link or self.link < 1:
            raise ValueError(f'link: expected a follower index >= 1, got {self.link!r}')
        for name, low, strict in (('start_s', 0.0, False), ('duration_s', 0.0, True),
                                  ('lag_s', 0.0, True), ('noise_std_mps2', 0.0, False)):
            value = getattr(self, name)
            if not (math.isfinite(value) and (value > low if strict else value >= low)):
                raise ValueError(f'{name}: expected a finite number {">" if strict else ">="} '
                                 f'{low:g}, got {value!r}')
        if not math.isfinite(self.value):
            raise ValueError(f'value: expected a finite number, got {self.value!r}')

    @property
    def end_s(self) -> float:
        """Link time the attack ends (s, excluded)."""
        return self.start_s + self.duration_s

    def active(self, t_ns: int) -> bool:
        """
        Whether the attack forges the message sent at link time ``t_ns`` (integer ns).

        The window's ends are rounded to integer ns, so that a run on the period grid forges the
        periods ``[start_s, start_s + duration_s)`` whatever the floats' rounding.
        """
        return round(self.start_s * 1e9) <= t_ns < round(self.end_s * 1e9)


def attack_seed(link_seed: int) -> np.random.SeedSequence:
    """Return the seed of a link's attack generator: a stream beside the link model's own."""
    return np.random.SeedSequence([int(link_seed), 0xA77AC])


def to_text(attacks) -> str:
    """
    Return the relay's ``attacks`` parameter.

    ``kind,start_s,duration_s,value,lag_s,noise_std_mps2;...``, one group per attack.

    Floats in Python's round-trip form, so :func:`from_text` gives the same attacks bit for bit.
    """
    return _ATTACK_SEPARATOR.join(
        _FIELD_SEPARATOR.join((a.kind, *(repr(float(getattr(a, name))) for name in _NUMBERS)))
        for a in attacks)


_NUMBERS = ('start_s', 'duration_s', 'value', 'lag_s', 'noise_std_mps2')


def from_text(text: str, link: int) -> tuple:
    """
    Read :func:`to_text` back into the attacks on follower ``link``'s link.

    :raises ValueError: naming the attack (by position) and what was expected.
    """
    attacks = []
    for i, item in enumerate(part for part in text.split(_ATTACK_SEPARATOR) if part.strip()):
        fields = [field.strip() for field in item.split(_FIELD_SEPARATOR)]
        if len(fields) != 1 + len(_NUMBERS):
            raise ValueError(f'attacks[{i}]: expected kind,{",".join(_NUMBERS)}, got {item!r}')
        try:
            numbers = {name: float(value) for name, value in zip(_NUMBERS, fields[1:])}
        except ValueError:
            raise ValueError(f'attacks[{i}]: expected numbers after the kind, got {item!r}') \
                from None
        try:
            attacks.append(Attack(kind=fields[0], link=link, **numbers))
        except ValueError as error:
            raise ValueError(f'attacks[{i}].{error}') from None
    return tuple(attacks)


class Tamper:
    """
    The attacks on one link, applied to the values it carries in stamp order (module docstring).

    :param attacks: the link's :class:`Attack` s (any order of time; the first listed wins).
    :param seed: the link's attack seed (:func:`attack_seed`).
    """

    def __init__(self, attacks, seed) -> None:
        self.attacks = tuple(attacks)
        self._rng = np.random.default_rng(seed)
        self._keep_s = max((a.lag_s for a in self.attacks if a.kind == 'replay'), default=0.0)
        self._first_ns: int | None = None
        self._times_s: deque = deque()   # link times of the true controls kept, ascending
        self._values: deque = deque()    # their true values (m/s^2)
        self._at_start: dict = {}        # attack index -> the true control it started from
        #: How many messages an attack forged.
        self.forged = 0

    def value(self, stamp_ns: int, u: float) -> float:
        """Return the value the link carries for the true control ``u`` stamped ``stamp_ns``."""
        if self._first_ns is None:
            self._first_ns = stamp_ns
        t_ns = stamp_ns - self._first_ns
        t_s = t_ns / 1e9
        before = self._values[-1] if self._values else None
        self._remember(t_s, float(u))
        for i, attack in enumerate(self.attacks):
            if attack.active(t_ns):
                if i not in self._at_start:
                    self._at_start[i] = float(u) if before is None else before
                forged = self._forge(attack, self._at_start[i], t_s, float(u))
                if attack.noise_std_mps2 > 0.0:
                    forged += attack.noise_std_mps2 * float(self._rng.standard_normal())
                self.forged += 1
                return forged
        return u

    def _forge(self, attack, u_start, t_s, u):
        kind, value = attack.kind, attack.value
        if kind == 'bias':
            return u + value
        if kind == 'scale':
            return u * value
        if kind == 'ramp':
            return u + value * (t_s - attack.start_s)
        if kind == 'replay':
            i = bisect.bisect_right(self._times_s, t_s - attack.lag_s + 1e-12) - 1
            return self._values[max(i, 0)]
        if kind == 'freeze':
            return u_start
        return 2.0 * u_start - u + value  # collision

    def _remember(self, t_s, u):
        """Keep the true controls of the longest replay lag (and one more), in time order."""
        if self._times_s and t_s < self._times_s[-1]:
            return  # out of order: an older stamp than one kept (not a new control)
        self._times_s.append(t_s)
        self._values.append(u)
        while len(self._times_s) > 2 and self._times_s[1] <= t_s - self._keep_s - 1e-9:
            self._times_s.popleft()
            self._values.popleft()

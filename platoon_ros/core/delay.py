"""Seeded models of the radio link that carries ``u_{k-1}`` to vehicle k (Section V), and its statistics.

A :class:`LinkModel` decides the fate of each message sent over the link: whether it is lost and,
if not, after which delay (s) it arrives. Delay models (:data:`DELAY_MODELS`, chosen by
``LinkConfig.delay_model``):

``constant``
    Every message is delayed by ``delay_s``.
``uniform``
    Jitter below a nominal latency: the delay is uniform in ``[delay_s - jitter_s, delay_s]``,
    so ``delay_s`` is the worst case, the role the paper gives to theta (Remark on DSRC/WiFi).
``normal``
    The delay is normal with mean ``delay_s`` and standard deviation ``jitter_s``, clipped to
    ``[min_delay_s, max_delay_s]``.

Independently of the delay, each message is lost with probability ``loss_probability``
(i.i.d. Bernoulli losses).

Reproducibility. A model owns one ``numpy.random.default_rng(seed)`` and draws, for every
message and whatever its fate, in this order: one uniform number for the loss, then one number
for the delay (none for ``constant``). The same configuration and seed therefore give the same
sequence of fates bit for bit, and changing ``loss_probability`` leaves the delays of the
messages unchanged.

Adding a fault model (bursty Gilbert-Elliott loss, delay spikes, reordering, duplicates,
outages): a new field of :class:`LinkConfig` whose default disables the fault, its checks in
``LinkConfig.__post_init__``, and its draws appended after the existing ones in
:meth:`LinkModel.draw`, made only when the fault is enabled, so that existing configurations keep
their sequence of fates.

:class:`LinkStatistics` counts what a relay did with the messages of a link and summarises the
achieved delays (:func:`summarize_delays`: mean, p50, p99, max).
"""
import math
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

DELAY_MODELS = ('constant', 'uniform', 'normal')

#: How many of the latest deliveries :class:`LinkStatistics` keeps for its delay summaries
#: (100 s of a 100 Hz link).
DELAY_WINDOW = 10_000


def _check_seconds(name: str, value: float) -> None:
    """Raise ValueError naming ``name`` unless ``value`` is a finite, non-negative duration (s)."""
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f'{name}: expected a finite duration >= 0 s, got {value!r}')


@dataclass(frozen=True)
class LinkConfig:
    """What a link does to each message; validated on construction (ValueError naming the field).

    :param delay_model: one of :data:`DELAY_MODELS` (module docstring).
    :param delay_s: ``constant``: the delay; ``uniform``: the largest delay; ``normal``: the
        mean delay (s, >= 0).
    :param jitter_s: ``uniform``: width of the delay interval, at most ``delay_s``; ``normal``:
        standard deviation of the delay (s, >= 0); unused by ``constant``.
    :param min_delay_s: ``normal``: smallest delay after clipping (s, >= 0, at most ``delay_s``).
    :param max_delay_s: ``normal``: largest delay after clipping (s, at least ``delay_s``).
        ``min_delay_s <= max_delay_s`` is checked for every model; only ``normal`` clips.
    :param loss_probability: probability that a message is lost, in [0, 1].
    """

    delay_model: str = 'constant'
    delay_s: float = 0.0
    jitter_s: float = 0.0
    min_delay_s: float = 0.0
    max_delay_s: float = 1.0
    loss_probability: float = 0.0

    def __post_init__(self) -> None:
        if self.delay_model not in DELAY_MODELS:
            raise ValueError(f'delay_model: expected one of {DELAY_MODELS}, got {self.delay_model!r}')
        for name in ('delay_s', 'jitter_s', 'min_delay_s', 'max_delay_s'):
            _check_seconds(name, getattr(self, name))
        if self.max_delay_s < self.min_delay_s:
            raise ValueError(f'max_delay_s: expected at least min_delay_s = {self.min_delay_s!r} s, '
                             f'got {self.max_delay_s!r}')
        if self.delay_model == 'uniform' and self.jitter_s > self.delay_s:
            raise ValueError(f'jitter_s: expected at most delay_s = {self.delay_s!r} s for the uniform '
                             f'model (delays in [delay_s - jitter_s, delay_s] are >= 0), '
                             f'got {self.jitter_s!r}')
        if self.delay_model == 'normal' and not self.min_delay_s <= self.delay_s <= self.max_delay_s:
            raise ValueError(f'delay_s: expected the mean of the normal model within [min_delay_s, '
                             f'max_delay_s] = [{self.min_delay_s!r}, {self.max_delay_s!r}] s, '
                             f'got {self.delay_s!r}')
        if not 0.0 <= self.loss_probability <= 1.0:
            raise ValueError(f'loss_probability: expected a probability in [0, 1], '
                             f'got {self.loss_probability!r}')


@dataclass(frozen=True)
class Fate:
    """What the link does to one message.

    :param lost: True if the message never arrives.
    :param delay_s: its delay (s); drawn for lost messages too, so that the draws stay aligned.
    """

    lost: bool
    delay_s: float


class LinkModel:
    """Draws the :class:`Fate` of each message of one link, reproducibly from a seed.

    :param config: the link's :class:`LinkConfig`.
    :param seed: seed of the link's generator, an int >= 0.
    :raises ValueError: if ``seed`` is not an int >= 0.
    """

    def __init__(self, config: LinkConfig, seed: int) -> None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f'seed: expected an integer >= 0, got {seed!r}')
        self.config = config
        self._rng = np.random.default_rng(seed)

    def draw(self) -> Fate:
        """The fate of the next message; draws in the order of the module docstring."""
        config = self.config
        lost = bool(self._rng.random() < config.loss_probability)
        if config.delay_model == 'uniform':
            delay_s = self._rng.uniform(config.delay_s - config.jitter_s, config.delay_s)
        elif config.delay_model == 'normal':
            delay_s = np.clip(self._rng.normal(config.delay_s, config.jitter_s),
                              config.min_delay_s, config.max_delay_s)
        else:
            delay_s = config.delay_s
        return Fate(lost=lost, delay_s=float(delay_s))


@dataclass(frozen=True)
class DelaySummary:
    """Summary of a set of delays (s); every statistic is NaN when ``count`` is 0.

    Percentiles are numpy's default (linear interpolation between order statistics).
    """

    count: int
    mean_s: float
    p50_s: float
    p99_s: float
    max_s: float


def summarize_delays(delays_s: Iterable[float]) -> DelaySummary:
    """Mean, median, 99th percentile and maximum of ``delays_s`` (s)."""
    delays = np.fromiter(delays_s, dtype=float)
    if delays.size == 0:
        return DelaySummary(count=0, mean_s=math.nan, p50_s=math.nan, p99_s=math.nan, max_s=math.nan)
    p50, p99 = np.percentile(delays, [50.0, 99.0])
    return DelaySummary(count=int(delays.size), mean_s=float(delays.mean()), p50_s=float(p50),
                        p99_s=float(p99), max_s=float(delays.max()))


class LinkStatistics:
    """What a relay did with the messages of one link: counts since the start, recent delays.

    Counts: ``received`` (every message that reached the relay), ``dropped`` (lost by the link
    model), ``delivered`` (published onwards), ``late`` (delivered, but already overdue when it
    reached the relay). Delay summaries cover the latest ``window`` deliveries.

    :param window: how many deliveries the delay summaries cover (>= 1).
    """

    def __init__(self, window: int = DELAY_WINDOW) -> None:
        if window < 1:
            raise ValueError(f'window: expected at least 1 delivery, got {window!r}')
        self.received = 0
        self.dropped = 0
        self.delivered = 0
        self.late = 0
        self._achieved_s: deque[float] = deque(maxlen=window)
        self._errors_s: deque[float] = deque(maxlen=window)

    def record_received(self, lost: bool) -> None:
        """Count a message that reached the relay; ``lost`` if the link model dropped it."""
        self.received += 1
        self.dropped += int(lost)

    def record_delivery(self, achieved_delay_s: float, drawn_delay_s: float, late: bool) -> None:
        """Count a delivered message.

        :param achieved_delay_s: delivery time minus the message's stamp (s).
        :param drawn_delay_s: the delay its :class:`Fate` asked for (s).
        :param late: whether it was already overdue when it reached the relay.
        """
        self.delivered += 1
        self.late += int(late)
        self._achieved_s.append(achieved_delay_s)
        self._errors_s.append(achieved_delay_s - drawn_delay_s)

    def achieved_delays(self) -> DelaySummary:
        """Summary of the achieved delays (s) of the latest deliveries."""
        return summarize_delays(self._achieved_s)

    def delivery_errors(self) -> DelaySummary:
        """Summary of achieved minus drawn delay (s) of the latest deliveries: how much later than
        asked the relay delivered (scheduling error in realtime, rounding up to a tick in
        lockstep, lateness of overdue messages)."""
        return summarize_delays(self._errors_s)

    @property
    def degraded(self) -> bool:
        """True once any message was dropped or delivered late."""
        return self.dropped > 0 or self.late > 0

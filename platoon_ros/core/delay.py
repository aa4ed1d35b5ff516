"""
Seeded models of the radio link that carries ``u_{k-1}`` to vehicle k (Section V).

And its statistics.

A :class:`LinkModel` decides the fate of each message sent over the link: whether it is lost and,
if not, after which delay (s) it arrives, and whether a second copy arrives too. Delay models
(:data:`DELAY_MODELS`, chosen by ``LinkConfig.delay_model``):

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

Faults, each disabled by its defaults and independent of the others:

Bursty loss (Gilbert-Elliott)
    A two-state Markov chain, good and bad, that starts good. Each message first moves the
    chain (good to bad with probability ``ge_p_good_to_bad``, bad to good with
    ``ge_p_bad_to_good``), then is lost with the new state's probability (``ge_loss_good``,
    ``ge_loss_bad``). The chain is in the bad state a fraction p_gb / (p_gb + p_bg) of the
    messages and stays there 1 / p_bg messages on average. With ``ge_loss_bad = 1`` and
    ``ge_loss_good = 0`` (Gilbert's model) that fraction is the mean loss and 1 / p_bg the mean
    burst of consecutive losses: 20 % loss in bursts of 5 messages on average is p_bg = 0.2,
    p_gb = 0.05 (:meth:`LinkConfig.bursty`).
Delay spikes
    With probability ``spike_probability`` a message gets ``spike_delay_s`` on top of its drawn
    delay (beyond theta when ``delay_s + spike_delay_s > theta``).
Reordering
    With probability ``reorder_probability`` a message gets ``reorder_delay_s`` on top of its
    delay, so that the messages sent up to ``reorder_delay_s`` after it arrive before it.
Duplicates
    With probability ``duplicate_probability`` a message that is not lost arrives twice: the
    copy, with the same content, has its own draw from the delay model plus
    ``duplicate_delay_s``.
Outages
    ``outages_s`` lists windows ``(t1, t2)`` of link time (s). A message *sent* at link time t
    with ``t1 <= t < t2`` is lost; one sent before t1 still arrives, even inside the window.
    The caller gives the send time to :meth:`LinkModel.draw`; a link
    (platoon_ros.core.link) counts link time from its first message (the controls of period 0
    in a run: link time is run time).

Reproducibility. A model owns one ``numpy.random.default_rng(seed)`` and draws, for every
message and whatever its fate, in this order: one uniform number for the loss, then one number
for the delay (none for ``constant``); then, only for the faults enabled: two uniform numbers for
the Gilbert-Elliott chain (transition, loss), one for the spike, one for the reordering, and one
for the duplicate followed by one number for the copy's delay (none for ``constant``). Outages
draw nothing. The same configuration and seed therefore give the same sequence of fates bit for
bit; configurations without faults keep the fates they had before the faults existed; and
changing a probability leaves the delays of the messages unchanged.

Adding a fault model: a new field of :class:`LinkConfig` whose default disables the fault, its
checks in ``LinkConfig.__post_init__``, and its draws appended after the existing ones in
:meth:`LinkModel.draw`, made only when the fault is enabled, so that existing configurations keep
their sequence of fates.

:class:`LinkStatistics` counts what a relay did with the messages of a link, per fault, and
summarises the achieved delays (:func:`summarize_delays`: mean, p50, p99, max).
"""
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
import math
import re
from typing import NamedTuple

import numpy as np
from platoon_ros.core.fields import setting

DELAY_MODELS = ('constant', 'uniform', 'normal')
#: Upper end of every duration field's range (s).
MAX_DELAY_S = 60.0

#: The per-fault counts of :class:`LinkStatistics`.
FAULT_COUNTS = ('lost_random', 'lost_burst', 'lost_outage', 'spiked', 'reordered', 'duplicated',
                'out_of_order')

#: How many of the latest deliveries :class:`LinkStatistics` keeps for its delay summaries
#: (100 s of a 100 Hz link).
DELAY_WINDOW = 10_000


def _check_seconds(name: str, value: float) -> None:
    """Raise ValueError naming ``name`` unless ``value`` is a finite, non-negative duration (s)."""
    if not (math.isfinite(value) and value >= 0.0):
        raise ValueError(f'{name}: expected a finite duration >= 0 s, got {value!r}')


def _check_probability(name: str, value: float) -> None:
    """Raise ValueError naming ``name`` unless ``value`` is in [0, 1]."""
    if not 0.0 <= value <= 1.0:
        raise ValueError(f'{name}: expected a probability in [0, 1], got {value!r}')


@dataclass(frozen=True)
class LinkConfig:
    """
    What a link does to each message; validated on construction (ValueError naming the field).

    :param delay_model: one of :data:`DELAY_MODELS` (module docstring).
    :param delay_s: ``constant``: the delay; ``uniform``: the largest delay; ``normal``: the
        mean delay (s, >= 0).
    :param jitter_s: ``uniform``: width of the delay interval, at most ``delay_s``; ``normal``:
        standard deviation of the delay (s, >= 0); unused by ``constant``.
    :param min_delay_s: ``normal``: smallest delay after clipping (s, >= 0, at most ``delay_s``).
    :param max_delay_s: ``normal``: largest delay after clipping (s, at least ``delay_s``).
        ``min_delay_s <= max_delay_s`` is checked for every model; only ``normal`` clips.
    :param loss_probability: probability that a message is lost, in [0, 1].
    :param ge_p_good_to_bad: Gilbert-Elliott chain: probability of moving from the good to the
        bad state at a message, in [0, 1]; 0 (and ``ge_loss_good`` 0) disables bursty loss.
    :param ge_p_bad_to_good: probability of moving from the bad to the good state, in [0, 1];
        1 / ``ge_p_bad_to_good`` messages is the mean stay in the bad state.
    :param ge_loss_good: probability that a message is lost in the good state, in [0, 1].
    :param ge_loss_bad: probability that a message is lost in the bad state, in [0, 1].
    :param spike_probability: probability that a message's delay spikes, in [0, 1].
    :param spike_delay_s: what a spike adds to the delay (s, >= 0).
    :param reorder_probability: probability that a message is held back for reordering, in [0, 1].
    :param reorder_delay_s: what holding back adds to the delay (s, > 0 when
        ``reorder_probability`` > 0).
    :param duplicate_probability: probability that a message arrives twice, in [0, 1].
    :param duplicate_delay_s: what the copy's delay adds to its own draw from the delay model (s,
        >= 0).
    :param outages_s: windows ``(t1, t2)`` of link time (s), 0 <= t1 < t2: messages sent in
        ``[t1, t2)`` are lost.
    """

    delay_model: str = setting('constant', 'delay distribution of the link', choices=DELAY_MODELS)
    delay_s: float = setting(
        0.0, 'constant: the delay; uniform: the largest delay; normal: the mean delay (s)',
        minimum=0.0, maximum=MAX_DELAY_S)
    jitter_s: float = setting(
        0.0, 'uniform: delays in [delay_s - jitter_s, delay_s]; normal: standard deviation '
        '(s)', minimum=0.0, maximum=MAX_DELAY_S)
    min_delay_s: float = setting(0.0, 'normal: smallest delay after clipping (s)', minimum=0.0,
                                 maximum=MAX_DELAY_S)
    max_delay_s: float = setting(1.0, 'normal: largest delay after clipping (s)', minimum=0.0,
                                 maximum=MAX_DELAY_S)
    loss_probability: float = setting(0.0, 'probability that a message is lost (i.i.d.)',
                                      minimum=0.0, maximum=1.0)
    ge_p_good_to_bad: float = setting(
        0.0, 'bursty loss: probability that the Gilbert-Elliott chain moves from good '
        'to bad at a message (0: no bursty loss)', minimum=0.0, maximum=1.0)
    ge_p_bad_to_good: float = setting(
        1.0, 'bursty loss: probability of moving from bad to good (1/mean stay in '
        'bad, messages)', minimum=0.0, maximum=1.0)
    ge_loss_good: float = setting(0.0, 'bursty loss: loss probability in the good state',
                                  minimum=0.0, maximum=1.0)
    ge_loss_bad: float = setting(1.0, 'bursty loss: loss probability in the bad state',
                                 minimum=0.0, maximum=1.0)
    spike_probability: float = setting(0.0, "probability that a message's delay spikes",
                                       minimum=0.0, maximum=1.0)
    spike_delay_s: float = setting(0.0, 'what a spike adds to the delay (s)', minimum=0.0,
                                   maximum=MAX_DELAY_S)
    reorder_probability: float = setting(
        0.0, 'probability that a message is held back behind newer ones', minimum=0.0, maximum=1.0)
    reorder_delay_s: float = setting(
        0.0, 'what holding back adds to the delay (s; > 0 if reorder_probability > 0)',
        minimum=0.0, maximum=MAX_DELAY_S)
    duplicate_probability: float = setting(0.0, 'probability that a message is delivered twice',
                                           minimum=0.0, maximum=1.0)
    duplicate_delay_s: float = setting(
        0.0, "what the copy's delay adds to its own draw from the delay model (s)", minimum=0.0,
        maximum=MAX_DELAY_S)
    outages_s: tuple[tuple[float, float], ...] = setting((
    ), 'outage windows of link time [t1_0, t2_0, t1_1, t2_1, ...] (s): messages sent in [t1, t2) '
       'are lost; '
                                                         'link time 0 is the first message',
                                                         windows=True)

    def __post_init__(self) -> None:
        if self.delay_model not in DELAY_MODELS:
            raise ValueError(
                f'delay_model: expected one of {DELAY_MODELS}, got {self.delay_model!r}')
        for name in ('delay_s', 'jitter_s', 'min_delay_s', 'max_delay_s', 'spike_delay_s',
                     'reorder_delay_s', 'duplicate_delay_s'):
            _check_seconds(name, getattr(self, name))
        if self.max_delay_s < self.min_delay_s:
            raise ValueError(
                f'max_delay_s: expected at least min_delay_s = {self.min_delay_s!r} s, '
                f'got {self.max_delay_s!r}')
        if self.delay_model == 'uniform' and self.jitter_s > self.delay_s:
            raise ValueError(
                f'jitter_s: expected at most delay_s = {self.delay_s!r} s for the uniform '
                f'model (delays in [delay_s - jitter_s, delay_s] are >= 0), '
                f'got {self.jitter_s!r}')
        if self.delay_model == 'normal' and \
                not self.min_delay_s <= self.delay_s <= self.max_delay_s:
            raise ValueError(
                f'delay_s: expected the mean of the normal model within [min_delay_s, '
                f'max_delay_s] = [{self.min_delay_s!r}, {self.max_delay_s!r}] s, '
                f'got {self.delay_s!r}')
        for name in ('loss_probability', 'ge_p_good_to_bad', 'ge_p_bad_to_good', 'ge_loss_good',
                     'ge_loss_bad', 'spike_probability', 'reorder_probability',
                     'duplicate_probability'):
            _check_probability(name, getattr(self, name))
        if self.reorder_probability > 0.0 and self.reorder_delay_s == 0.0:
            raise ValueError('reorder_delay_s: expected a duration > 0 s when reorder_probability '
                             f'= {self.reorder_probability!r} > 0 (it is what reorders), got 0.0')
        windows = []
        for i, window in enumerate(self.outages_s):
            try:
                t1, t2 = (float(t) for t in window)
            except (TypeError, ValueError):  # not a pair of numbers
                t1 = t2 = math.nan
            if not (math.isfinite(t1) and math.isfinite(t2) and 0.0 <= t1 < t2):
                raise ValueError(f'outages_s[{i}]: expected a window [t1, t2] of link time with '
                                 f'0 <= t1 < t2 (s), got {window!r}')
            windows.append((t1, t2))
        object.__setattr__(self, 'outages_s', tuple(windows))

    @classmethod
    def bursty(cls, mean_loss: float, mean_burst: float, **fields) -> 'LinkConfig':
        """
        Return a link with Gilbert's bursty loss.

        ``mean_loss`` of the messages lost, in bursts of ``mean_burst`` consecutive messages on
        average (module docstring).

        Loss is certain in the bad state and impossible in the good one; the chain leaves the bad
        state with p_bg = 1 / mean_burst and enters it with p_gb = p_bg * mean_loss / (1 -
        mean_loss), so that its stationary bad fraction p_gb / (p_gb + p_bg) is ``mean_loss``.

        :param mean_loss: stationary fraction of lost messages, in [0, 1).
        :param mean_burst: mean number of consecutive lost messages, >= 1.
        :param fields: the other fields of the configuration (delay model, other faults).
        :raises ValueError: naming ``mean_loss`` or ``mean_burst``, if out of range or if p_gb
            would exceed 1 (bursts too short for that much loss: mean_burst < mean_loss / (1 -
            mean_loss)).
        """
        if not 0.0 <= mean_loss < 1.0:
            raise ValueError(f'mean_loss: expected a fraction in [0, 1), got {mean_loss!r}')
        if not (math.isfinite(mean_burst) and mean_burst >= 1.0):
            raise ValueError(
                f'mean_burst: expected a finite number of messages >= 1, got {mean_burst!r}')
        p_bad_to_good = 1.0 / mean_burst
        p_good_to_bad = p_bad_to_good * mean_loss / (1.0 - mean_loss)
        if p_good_to_bad > 1.0:
            raise ValueError(f'mean_burst: expected at least mean_loss / (1 - mean_loss) = '
                             f'{mean_loss / (1.0 - mean_loss):.6g} messages for a mean loss of '
                             f'{mean_loss!r}, got {mean_burst!r}')
        return cls(ge_p_good_to_bad=p_good_to_bad, ge_p_bad_to_good=p_bad_to_good,
                   ge_loss_good=0.0, ge_loss_bad=1.0, **fields)

    @property
    def bursty_loss(self) -> bool:
        """Whether the Gilbert-Elliott chain can lose messages (it starts in the good state)."""
        return self.ge_p_good_to_bad > 0.0 or self.ge_loss_good > 0.0

    def always_within(self, theta_s: float) -> bool:
        """
        Whether every message surely arrives, at most ``theta_s`` (s) after it was sent.

        No loss of any kind, and no delay (with spikes and reordering) above ``theta_s``.
        """
        if self.loss_probability > 0.0 or self.bursty_loss or self.outages_s:
            return False
        longest_s = self.max_delay_s if self.delay_model == 'normal' else self.delay_s
        if self.spike_probability > 0.0:
            longest_s += self.spike_delay_s
        if self.reorder_probability > 0.0:
            longest_s += self.reorder_delay_s
        return longest_s <= theta_s


def link_seed(seed: int, k: int) -> int:
    """Seed of the link that carries ``u_{k-1}`` to vehicle k in a run seeded ``seed``."""
    return seed * 1000 + k


class Fate(NamedTuple):
    """
    What the link does to one message.

    What the link does to one message (a NamedTuple: one is made per message, and a frozen
    dataclass cost five times as much to build).

    :param lost: True if the message never arrives (for any of the reasons below).
    :param delay_s: its delay (s), spike and reordering included; drawn for lost messages too,
        so that the draws stay aligned.
    :param lost_random: lost by the i.i.d. loss (``loss_probability``).
    :param lost_burst: lost by the Gilbert-Elliott chain.
    :param lost_outage: sent during an outage.
    :param spiked: ``delay_s`` includes a spike.
    :param reordered: ``delay_s`` includes the reordering delay.
    :param duplicate_delay_s: delay (s) of a second copy of the message; None if there is none
        (always None for a lost message).
    """

    lost: bool
    delay_s: float
    lost_random: bool = False
    lost_burst: bool = False
    lost_outage: bool = False
    spiked: bool = False
    reordered: bool = False
    duplicate_delay_s: float | None = None


class LinkModel:
    """
    Draws the :class:`Fate` of each message of one link, reproducibly from a seed.

    :param config: the link's :class:`LinkConfig`.
    :param seed: seed of the link's generator, an int >= 0.
    :raises ValueError: if ``seed`` is not an int >= 0.
    """

    def __init__(self, config: LinkConfig, seed: int) -> None:
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f'seed: expected an integer >= 0, got {seed!r}')
        self.config = config
        self._rng = np.random.default_rng(seed)
        self._bad = False  # state of the Gilbert-Elliott chain; it starts good

    def draw(self, sent_s: float = 0.0) -> Fate:
        """
        Return the fate of the next message; draws in the order of the module docstring.

        :param sent_s: link time (s) at which the message is sent; only outages use it.
        """
        config = self.config
        lost_random = bool(self._rng.random() < config.loss_probability)
        delay_s = self._delay_s()
        lost_burst = config.bursty_loss and self._burst_loss()
        spiked = config.spike_probability > 0.0 and bool(
            self._rng.random() < config.spike_probability)
        reordered = (config.reorder_probability > 0.0
                     and bool(self._rng.random() < config.reorder_probability))
        copy_delay_s = None
        if config.duplicate_probability > 0.0:
            duplicated = bool(self._rng.random() < config.duplicate_probability)
            delay_of_copy_s = self._delay_s() + config.duplicate_delay_s
            if duplicated:
                copy_delay_s = delay_of_copy_s
        lost_outage = bool(config.outages_s) and any(t1 <= sent_s < t2
                                                     for t1, t2 in config.outages_s)
        lost = lost_random or lost_burst or lost_outage
        if spiked:
            delay_s += config.spike_delay_s
        if reordered:
            delay_s += config.reorder_delay_s
        return Fate(lost=lost, delay_s=float(delay_s), lost_random=lost_random,
                    lost_burst=lost_burst, lost_outage=lost_outage, spiked=spiked,
                    reordered=reordered, duplicate_delay_s=None if lost else copy_delay_s)

    def _delay_s(self) -> float:
        """One draw from the delay model (s); no draw for ``constant``."""
        config = self.config
        if config.delay_model == 'uniform':
            return float(self._rng.uniform(config.delay_s - config.jitter_s, config.delay_s))
        if config.delay_model == 'normal':
            return float(np.clip(self._rng.normal(config.delay_s, config.jitter_s),
                                 config.min_delay_s, config.max_delay_s))
        return config.delay_s

    def _burst_loss(self) -> bool:
        """Move the Gilbert-Elliott chain (one draw), then draw the loss in its new state (one)."""
        config = self.config
        leave = config.ge_p_bad_to_good if self._bad else config.ge_p_good_to_bad
        if self._rng.random() < leave:
            self._bad = not self._bad
        loss = config.ge_loss_bad if self._bad else config.ge_loss_good
        return bool(self._rng.random() < loss)


@dataclass(frozen=True)
class DelaySummary:
    """
    Summary of a set of delays (s); every statistic is NaN when ``count`` is 0.

    Percentiles are numpy's default (linear interpolation between order statistics).
    """

    count: int
    mean_s: float
    p50_s: float
    p99_s: float
    max_s: float


def summarize_delays(delays_s: Sequence[float] | np.ndarray) -> DelaySummary:
    """Mean, median, 99th percentile and maximum of ``delays_s`` (s)."""
    delays = np.asarray(delays_s, dtype=float)
    if delays.size == 0:
        return DelaySummary(count=0, mean_s=math.nan, p50_s=math.nan, p99_s=math.nan,
                            max_s=math.nan)
    p50, p99 = np.percentile(delays, [50.0, 99.0])
    return DelaySummary(count=int(delays.size), mean_s=float(delays.mean()), p50_s=float(p50),
                        p99_s=float(p99), max_s=float(delays.max()))


class _Window:
    """
    The latest ``size`` values appended (floats), kept in a preallocated array.

    So that a summary reads them without copying a deque of Python floats (the relay publishes one
    every ``stats_period_s``).
    """

    def __init__(self, size: int) -> None:
        self._data = np.empty(size)
        self._count = 0

    def append(self, value: float) -> None:
        self._data[self._count % self._data.size] = value
        self._count += 1

    def values(self) -> np.ndarray:
        """Return the values kept, in storage order (not time order once it wrapped)."""
        return self._data[:min(self._count, self._data.size)]


class LinkStatistics:
    """
    What a relay did with the messages of one link: counts since the start, recent delays.

    Counts: ``received`` (every message that reached the relay), ``dropped`` (lost by the link
    model), ``delivered`` (publications onwards, copies included), ``late`` (delivered, but
    already overdue when it reached the relay). Per fault (:data:`FAULT_COUNTS`): ``lost_random``,
    ``lost_burst``, ``lost_outage`` (a message lost for two reasons counts in both, and once in
    ``dropped``); among the messages not lost, ``spiked``, ``reordered`` (held back) and
    ``duplicated`` (copies made); and ``out_of_order``, publications of a message older (by
    stamp) than one published before it, which is what reordering and large jitter do. Delay
    summaries cover the latest ``window`` deliveries.

    :param window: how many deliveries the delay summaries cover (>= 1).
    """

    def __init__(self, window: int = DELAY_WINDOW) -> None:
        if window < 1:
            raise ValueError(f'window: expected at least 1 delivery, got {window!r}')
        self.received = 0
        self.dropped = 0
        self.delivered = 0
        self.late = 0
        self.lost_random = 0
        self.lost_burst = 0
        self.lost_outage = 0
        self.spiked = 0
        self.reordered = 0
        self.duplicated = 0
        self.out_of_order = 0
        self._newest_stamp_ns: int | None = None
        self._achieved_s = _Window(window)
        self._errors_s = _Window(window)

    def record_received(self, fate: Fate) -> None:
        """
        Count a message that reached the relay and the :class:`Fate` drawn for it.

        Count a message that reached the relay and the :class:`Fate` the link model drew for it.
        """
        self.received += 1
        self.dropped += fate.lost
        self.lost_random += fate.lost_random
        self.lost_burst += fate.lost_burst
        self.lost_outage += fate.lost_outage
        if not fate.lost:
            self.spiked += fate.spiked
            self.reordered += fate.reordered
            self.duplicated += fate.duplicate_delay_s is not None

    def record_delivery(self, achieved_delay_s: float, drawn_delay_s: float, late: bool,
                        stamp_ns: int) -> None:
        """
        Count a publication of a message (an original or a copy).

        :param achieved_delay_s: delivery time minus the message's origin (s).
        :param drawn_delay_s: the delay its :class:`Fate` asked for (s).
        :param late: whether it was already overdue when it reached the relay.
        :param stamp_ns: its ``header.stamp`` (ns), to count deliveries out of order.
        """
        self.delivered += 1
        self.late += int(late)
        if self._newest_stamp_ns is not None and stamp_ns < self._newest_stamp_ns:
            self.out_of_order += 1
        else:
            self._newest_stamp_ns = stamp_ns
        self._achieved_s.append(achieved_delay_s)
        self._errors_s.append(achieved_delay_s - drawn_delay_s)

    def achieved_delays(self) -> DelaySummary:
        """Summary of the achieved delays (s) of the latest deliveries."""
        return summarize_delays(self._achieved_s.values())

    def delivery_errors(self) -> DelaySummary:
        """
        Summary of achieved minus drawn delay (s) of the latest deliveries.

        How much later than asked the relay delivered (scheduling error in realtime, rounding up to
        a tick in lockstep, lateness of overdue messages).
        """
        return summarize_delays(self._errors_s.values())

    def fault_counts(self) -> dict[str, int]:
        """Return the per-fault counts, by name (:data:`FAULT_COUNTS`)."""
        return {name: getattr(self, name) for name in FAULT_COUNTS}

    @property
    def degraded(self) -> bool:
        """
        Return True once any message was dropped, delivered late, spiked.

        Held back or duplicated (not for deliveries out of order alone: jitter larger than the
        period does that).
        """
        return (self.dropped > 0 or self.late > 0
                or self.spiked + self.reordered + self.duplicated > 0)


# --- a link's status on /diagnostics -------------------------------------------------------------

#: The counts of a link's status: its :class:`LinkStatistics`' (:data:`FAULT_COUNTS` among them),
#: the copies its link holds (``held``) and the messages its relay refused (``rejected_encoding``).
LINK_COUNTS = ('received', 'delivered', 'dropped', 'late', 'held', *FAULT_COUNTS,
               'rejected_encoding')
#: Its delay summaries over the latest deliveries (s): the achieved delays
#: (:meth:`LinkStatistics.achieved_delays`) and achieved minus drawn
#: (:meth:`LinkStatistics.delivery_errors`).
LINK_DELAYS = ('delay_mean_s', 'delay_p50_s', 'delay_p99_s', 'delay_max_s',
               'delivery_error_p50_s', 'delivery_error_p99_s', 'delivery_error_max_s')
#: The DDS endpoints its relay is matched with, each optional (``clock_publishers`` only in
#: lockstep).
LINK_ENDPOINTS = ('input_publishers', 'output_subscribers', 'clock_publishers')
#: Its configuration: every :class:`LinkConfig` field, then the relay's time ``mode`` and link
#: ``seed``.
LINK_SETTINGS = (*(f.name for f in fields(LinkConfig)), 'mode', 'seed')
_OUTAGE = re.compile(r'\[([^,\[\]]+), ([^,\[\])]+)\)')


class LinkStatus(NamedTuple):
    """A link's status read back from its key/value pairs (:func:`parse_link_status`)."""

    counts: dict      # LINK_COUNTS -> int
    delays_s: dict    # LINK_DELAYS -> float (s; NaN before the first delivery)
    endpoints: dict   # those of LINK_ENDPOINTS the status has -> int
    config: LinkConfig
    mode: str
    seed: int


def link_status_values(stats: LinkStatistics, config: LinkConfig, *, held: int, mode: str,
                       seed: int, rejected_encoding: int = 0,
                       endpoints: Mapping[str, int] | None = None) -> dict[str, str]:
    """
    Return the key/value pairs of a link's /diagnostics status (``platoon/<link>``).

    As strings that :func:`parse_link_status` reads back exactly (``str`` of each number: Python's
    shortest round-trip form of a float).

    :param stats: the link's statistics.
    :param config: its configuration.
    :param held: copies the link holds, not yet released.
    :param mode: ``lockstep`` or ``realtime``.
    :param seed: the link's seed.
    :param rejected_encoding: messages the relay refused (not little-endian CDR).
    :param endpoints: matched DDS endpoints by :data:`LINK_ENDPOINTS` name.
    :returns: :data:`LINK_COUNTS`, the given endpoints, :data:`LINK_DELAYS` and
        :data:`LINK_SETTINGS`, in that order.
    """
    unknown = set(endpoints or {}) - set(LINK_ENDPOINTS)
    if unknown:
        raise ValueError(f'endpoints: expected some of {LINK_ENDPOINTS}, got {sorted(unknown)}')
    own = {'held': held, 'rejected_encoding': rejected_encoding}
    achieved, errors = stats.achieved_delays(), stats.delivery_errors()
    delays = {
        'delay_mean_s': achieved.mean_s,
        'delay_p50_s': achieved.p50_s,
        'delay_p99_s': achieved.p99_s,
        'delay_max_s': achieved.max_s,
        'delivery_error_p50_s': errors.p50_s,
        'delivery_error_p99_s': errors.p99_s,
        'delivery_error_max_s': errors.max_s
    }
    settings = {f.name: getattr(config, f.name) for f in fields(LinkConfig)}
    settings['outages_s'] = ' '.join(f'[{float(t1)!r}, {float(t2)!r})'
                                     for t1, t2 in config.outages_s)
    values = {
        **{
            name: own[name] if name in own else getattr(stats, name)
            for name in LINK_COUNTS
        },
        **{
            name: endpoints[name]
            for name in LINK_ENDPOINTS if name in (endpoints or {})
        },
        **{
            name: delays[name]
            for name in LINK_DELAYS
        },
        **settings, 'mode': mode,
        'seed': seed
    }
    return {key: str(value) for key, value in values.items()}


def parse_link_status(values: Mapping[str, str]) -> LinkStatus:
    """
    Read a link's status back from its key/value pairs.

    Read a link's status back from its key/value pairs (:func:`link_status_values`; values may
    already be numbers, as a bag reader that parses them gives them).

    :raises ValueError: naming the key that is missing or does not hold what it should, or the
        configuration field that is out of range.
    """
    def read(key, kind):
        if key not in values:
            raise ValueError(f'{key}: missing from the link status (it has {sorted(values)})')
        try:
            return kind(str(values[key]))
        except ValueError:
            raise ValueError(
                f'{key}: expected {kind.__name__ if kind in (int, float) else "a value"}, got '
                f'{values[key]!r}') from None

    def outages(text):
        windows = _OUTAGE.findall(text)
        if _OUTAGE.sub('', text).strip():
            raise ValueError(text)
        return tuple((float(t1), float(t2)) for t1, t2 in windows)

    kinds = {f.name: {str: str, float: float}.get(f.type, outages) for f in fields(LinkConfig)}
    config = {name: read(name, kind) for name, kind in kinds.items()}
    return LinkStatus(
        counts={name: read(name, int)
                for name in LINK_COUNTS},
        delays_s={name: read(name, float)
                  for name in LINK_DELAYS},
        endpoints={name: read(name, int)
                   for name in LINK_ENDPOINTS if name in values}, config=LinkConfig(**config),
        mode=read('mode', str), seed=read('seed', int))

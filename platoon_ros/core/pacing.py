"""
The paced clock of a realtime run: simulated time that runs at ``pace`` times the wall clock.

A realtime run at pace R (0 < R <= 1, simulated seconds per wall second; platoon_ros.core.timing's
``pace``) keeps every timing rule of realtime (the plant's tick, the relays' delays and jitter, the
followers' waits, the watchdog, lane events, the start) in simulated time, which the nodes read
from the wall clock through :class:`PacedClock`::

    sim_ns = t0_ns + (wall_ns - t0_ns) * R        wall_ns = t0_ns + (sim_ns - t0_ns) / R

with ``t0_ns`` the run's start as the plant publishes it on /plant/start_time (the stamp of period
0). At R = 1 the clock is the wall clock (stamps are wall times, as in an unpaced run). Nothing
else changes: no barrier, no handshake per period; a control late by the clock is late.

:class:`Slip` is how the run measures whether the machine kept the pace (docs/architecture.md,
"Time"): a run in which a node's ticks or readings came later than :data:`SLIP_MARGIN_PERIODS`
control periods of simulated time in more than :data:`SLIP_TOLERANCE` of the periods measured the
machine, not the controller, and is INVALID (:func:`pace_verdict`).
"""
from dataclasses import dataclass
import math

#: A tick or a reading later than this many control periods (of simulated time) slipped.
SLIP_MARGIN_PERIODS = 0.5
#: A vehicle counts the slip of its readings from this long after the period it started at (s,
#: simulated), at the run's start as when it joins a running platoon: its first readings come late
#: by its process's first callbacks (paper_delay, one process per node, pace 0.3, quiet machine:
#: 3-6 of each follower's first 25 readings slipped, none after; a joiner's start adds
#: discovery), which is a start's cost, not the machine losing the run's pace.
SLIP_SETTLE_S = 0.5


def check_pace(pace):
    """Return ``pace`` (simulated s per wall s) as a float, or ValueError naming it."""
    if not (isinstance(pace, (int, float)) and math.isfinite(pace) and 0.0 < pace <= 1.0):
        raise ValueError(f'pace: expected simulated seconds per wall second in (0, 1], '
                         f'got {pace!r}')
    return float(pace)


class PacedClock:
    """
    Simulated time from wall time at a pace, anchored at the run's start (module docstring).

    :param pace: simulated seconds per wall second, 0 < pace <= 1.
    :param t0_ns: the run's start (ns), the same instant in both time bases; None until known
        (then only pace 1 converts, as the identity).
    """

    def __init__(self, pace: float, t0_ns: int | None = None) -> None:
        self.pace = check_pace(pace)
        self.t0_ns = t0_ns

    @property
    def known(self) -> bool:
        """Whether the clock can convert: its start is known, or the pace is 1."""
        return self.t0_ns is not None or self.pace == 1.0

    def sim_ns(self, wall_ns: int) -> int:
        """Return the simulated time (ns) at wall time ``wall_ns`` (ns)."""
        if self.pace == 1.0:
            return int(wall_ns)
        self._require_start()
        return self.t0_ns + int(round((wall_ns - self.t0_ns) * self.pace))

    def wall_ns(self, sim_ns: int) -> int:
        """Return the wall time (ns) at which the simulated time is ``sim_ns`` (ns)."""
        if self.pace == 1.0:
            return int(sim_ns)
        self._require_start()
        return self.t0_ns + int(round((sim_ns - self.t0_ns) / self.pace))

    def wall_s(self, sim_s: float) -> float:
        """Return a duration of ``sim_s`` simulated seconds in wall seconds."""
        return sim_s / self.pace

    def _require_start(self):
        if self.t0_ns is None:
            raise RuntimeError('PacedClock: the run has not started (t0_ns unknown); a paced '
                               'clock converts only from the start on /plant/start_time')


class Slip:
    """
    How late a node's clock-driven events came against their due time, in simulated time.

    The plant feeds it each tick (how late against its grid point), a vehicle each reading (how
    late it arrived against its stamp). ``slipped`` counts the events later than ``margin_ns``.

    :param period_ns: control period (ns of simulated time).
    :param margin_periods: lateness (control periods) beyond which an event slipped.
    """

    def __init__(self, period_ns: int, margin_periods: float = SLIP_MARGIN_PERIODS) -> None:
        if not period_ns > 0:
            raise ValueError(f'period_ns: expected a control period > 0 ns, got {period_ns!r}')
        self.margin_ns = int(margin_periods * period_ns)
        self.count = 0
        self.slipped = 0
        self.max_ns = 0
        self._sum_ns = 0

    def add(self, late_ns: int) -> None:
        """Count one event ``late_ns`` (ns of simulated time; < 0: early) after its due time."""
        late_ns = max(0, int(late_ns))
        self.count += 1
        self._sum_ns += late_ns
        self.max_ns = max(self.max_ns, late_ns)
        self.slipped += late_ns > self.margin_ns

    @property
    def mean_ns(self) -> float:
        """Mean lateness (ns of simulated time), 0 before the first event."""
        return self._sum_ns / self.count if self.count else 0.0

    def values(self) -> dict:
        """Return the counts for /diagnostics, as strings: events, slipped, max and mean."""
        return {'slip_events': str(self.count), 'slipped': str(self.slipped),
                'slip_max_s': f'{self.max_ns * 1e-9:.6f}',
                'slip_mean_s': f'{self.mean_ns * 1e-9:.6f}'}


#: A run is INVALID when more than this share of a node's clock-driven events slipped.
SLIP_TOLERANCE = 0.01


@dataclass(frozen=True)
class PaceVerdict:
    """
    Whether a realtime run kept its pace (module docstring), from its nodes' last statuses.

    :param pace: the run's pace (simulated s per wall s).
    :param slipped: node status name -> (events that slipped, events), for each node that counts.
    :param slip_max_s: the latest any of those events came (s of simulated time).
    :param tick_rtf: the ticks' real-time factor, simulated over wall time from period 0 to the
        last period (None if unknown).
    :param held_pace: the pace that would have held (simulated s per wall s), for an INVALID run.
    """

    pace: float
    slipped: dict
    slip_max_s: float
    tick_rtf: float | None
    held_pace: float | None

    @property
    def invalid(self) -> bool:
        """Whether some node's slipped share is above :data:`SLIP_TOLERANCE`."""
        return any(n > SLIP_TOLERANCE * max(1, count) for n, count in self.slipped.values())

    def as_dict(self) -> dict:
        """Return the verdict for a run's JSON summary."""
        return {'pace': self.pace, 'invalid': self.invalid, 'slip_max_s': self.slip_max_s,
                'tick_real_time_factor': self.tick_rtf, 'slipped': {
                    name: {'slipped': n, 'events': count}
                    for name, (n, count) in self.slipped.items()},
                'held_pace': self.held_pace if self.invalid else None}

    def line(self) -> str:
        """Return the one stdout line of the verdict."""
        rtf = '' if self.tick_rtf is None else f', ticks at real-time factor {self.tick_rtf:.3f}'
        worst = max(self.slipped.items(), key=lambda item: item[1][0] / max(1, item[1][1]),
                    default=None)
        if not self.invalid:
            return (f'pace {self.pace:g}: held (latest tick or reading '
                    f'{self.slip_max_s * 1e3:.1f} ms late{rtf})')
        name, (n, count) = worst
        events = 'ticks' if name.endswith('plant') else 'readings'  # what a node times (Slip)
        return (f'INVALID: the machine did not hold pace {self.pace:g}: {n} of the {count} '
                f'{events} of {name} came late (up to {self.slip_max_s * 1e3:.1f} ms of '
                f'simulated time{rtf}); '
                f'pace {self.held_pace:.2g} would have held')


def pace_verdict(statuses, period_s: float, calibrated: float | None = None) -> PaceVerdict | None:
    """
    Return the :class:`PaceVerdict` of a realtime run, or None if no status has its pace.

    :param statuses: node status name -> its key/value strings (the last of each node; the plant's
        final one, whose ``pace``, ``slip_*`` and ``tick_wall_s`` the plant writes).
    :param period_s: control period (s).
    :param calibrated: the pace the calibration measured for this plan, if it ran: the pace that
        would have held, else estimated from the slip as pace * T / (T + the latest slip).
    """
    plant = next((s for s in statuses.values() if 'pace' in s and 'tick_wall_s' in s), None)
    if plant is None:
        return None
    pace = float(plant['pace'])
    slipped = {name: (int(s['slipped']), int(s['slip_events'])) for name, s in statuses.items()
               if 'slipped' in s and 'slip_events' in s}
    slip_max_s = max((float(s['slip_max_s']) for s in statuses.values() if 'slip_max_s' in s),
                     default=0.0)
    wall_s = float(plant['tick_wall_s'])
    periods = int(plant.get('periods', 0))
    tick_rtf = periods * period_s / wall_s if wall_s > 0 and periods else None
    estimate = pace * period_s / (period_s + slip_max_s)
    held = estimate if calibrated is None else min(calibrated, estimate)
    return PaceVerdict(pace, slipped, slip_max_s, tick_rtf, held)

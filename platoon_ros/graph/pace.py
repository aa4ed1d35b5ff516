"""
The pace of a realtime run: ``auto`` measures it, an explicit one is checked.

Capacity is measured by a calibration before the run's period 0, in two steps, each a short run
of the same plan (the same scenario, the same processes) in the run's :data:`CALIBRATION_DIR`
(removed once measured):

1. A lockstep run of :data:`CALIBRATION_S` of simulated time, whose real-time factor F after
   start-up is what the graph can do with a barrier. An asynchronous run needs headroom, so the
   first pace to try is ``min(1, MARGIN * F)``, rounded down to :data:`PACE_STEP` (at least one
   step).
2. Warm-ups: realtime runs at the pace to try, whose ticks last :data:`WARMUP_WALL_S` of wall time
   and at least :data:`WARMUP_PERIODS` control periods. Lockstep measures throughput; a graph that
   stalls for 100 ms and more beside CPU-bound processes (docs/performance.md, "Beside CPU
   hogs") it does not see, a paced run does. A pace held if its warm-up is not INVALID
   (platoon_ros.core.pacing), at most :data:`WARMUP_LATE_SHARE` of its controls after its start
   missed their period (half a run's 1 %, since a short run measures a share with noise), and
   at most :data:`WARMUP_HELD_SHARE` of its followers' periods after their start held a
   predecessor control that the scenario's links did not lose (more than ``platoon sim`` of the
   warm-up held). A held period is a control too late for its follower's period: a relay's
   delay counts from when the control reached it, so each sender's latency, its own wait for its
   predecessor's control included, adds up along the string (nodes/delay_relay.py), in simulated
   time the wall latency times the pace; the offline run has none, and the two part there
   (paper_delay, one process per node, at 0.6 of a lockstep 1.84: the warm-up's controls on
   time, the run's followers held 10 % of their periods, the tail most, and saturated). Its
   start is left out, as the run's verdict leaves it out of the slip (core.pacing's
   SLIP_SETTLE_S): the counts from each node's first status at or after that settle, which a
   run's start costs once, whatever its length. If it did not, the next pace to try is
   :data:`BACKOFF` of it, stepped (at least a step lower); at most :data:`WARMUPS` warm-ups.

``auto`` runs at the pace that held. An explicit pace above the lockstep's is refused at once
(the warm-ups only go lower), naming it; one at or below it is checked by warm-ups from it: it
runs if it held itself, else it is refused with the pace that did. If none held, the run is
refused naming the paces tried (a run never goes at a pace that was not checked). Forced, an
explicit pace skips the calibration: the user insists, and the run's own slip says afterwards
whether it held.
"""
from dataclasses import dataclass
import math
import shutil

from platoon_ros.core.health import PLANT_STATUS, run_health, VEHICLE_STATUS
from platoon_ros.core.law import HELD
from platoon_ros.core.pacing import check_pace, pace_verdict, PaceVerdict, SLIP_SETTLE_S
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.graph.errors import GraphError
from platoon_ros.graph.runner import run_graph

#: Simulated time of the lockstep run (s), at most the scenario's duration.
CALIBRATION_S = 2.0
#: The share of the lockstep real-time factor the first warm-up is given.
MARGIN = 0.5
#: Paces are rounded down to a multiple of this (simulated s per wall s).
PACE_STEP = 0.05
#: A warm-up's ticks last this long (s of wall time) ...
WARMUP_WALL_S = 4.0
#: ... and at least this many control periods (at most the scenario's duration): a node's slip is
#: judged on its 300-odd readings after the start's settle, the late controls on the plant's
#: 1800-odd after its status of period 100 (6 vehicles, 10 ms).
WARMUP_PERIODS = 400
#: At most this many warm-ups, each at a lower pace than the one before ...
WARMUPS = 3
#: ... this share of it. Not the pace a slipped run's verdict says would have held: that one is
#: from its latest reading, a single stall, and was 2-7 times below what held beside CPU hogs
#: (docs/performance.md, "The warm-up"); nor half, which steps 0.15 down to 0.05.
BACKOFF = 2 / 3
#: A pace held if at most this share of its warm-up's controls missed their period: half a run's
#: 1 % (beside CPU hogs a warm-up with 0.88 % of its controls late held at 1 %, and the run after
#: it slipped in 1.15 % of a vehicle's readings: INVALID). Its slip is judged as a run's
#: (core.pacing.SLIP_TOLERANCE): half of a node's 300-400 readings is one or two, noise.
WARMUP_LATE_SHARE = 0.005
#: A pace held if at most this share of its warm-up's follower periods held a predecessor control
#: the links did not lose: a run's 1 %. Held periods move the gaps, not the run's validity: 1.5 %
#: of 5000 (paper_delay, 10 s at pace 0.6, one process per node) left every vehicle unsaturated,
#: the final gaps within 0.005 m of sim; from 2.7 % on, six runs of nine saturated a vehicle
#: (docs/performance.md, "A run's start and its held periods").
WARMUP_HELD_SHARE = 0.01

#: How a refusal names the way to insist, on the command line and from Python.
_FORCE = '--force-pace (from Python: force_pace=True)'
#: The calibration's run directory, inside the run's own (removed once measured).
CALIBRATION_DIR = 'pace_calibration'


def pace_value(value, option='pace'):
    """Return ``value`` (``auto`` or a number in (0, 1]) checked; GraphError naming ``option``."""
    if value == 'auto':
        return value
    try:
        return check_pace(float(value))
    except (TypeError, ValueError):
        raise GraphError(f'{option}: expected auto or simulated seconds per wall second in '
                         f'(0, 1], got {value!r}') from None


def stepped(pace):
    """Return ``pace`` rounded down to a multiple of :data:`PACE_STEP`, in [PACE_STEP, 1]."""
    return max(PACE_STEP, min(1.0, round(math.floor(pace / PACE_STEP + 1e-9) * PACE_STEP, 6)))


def pace_of_rate(factor):
    """Return the pace a lockstep real-time factor ``factor`` allows: MARGIN * factor, stepped."""
    if not (math.isfinite(factor) and factor > 0):
        raise ValueError(f'factor: expected a real-time factor > 0, got {factor!r}')
    return stepped(MARGIN * factor)


def calibrate(scenario, containers, run_dir):
    """
    Return the lockstep real-time factor after start-up of ``scenario``'s plan (module docstring).

    :param containers: the run's processes (platoon_ros.graph.runner.run_graph's ``containers``).
    :param run_dir: the run's directory: the calibration runs in its :data:`CALIBRATION_DIR`,
        removed once it has measured.
    """
    short = scenario.with_duration(min(scenario.duration_s, CALIBRATION_S))
    timing = {}
    _calibration_run(short, 'lockstep', containers, run_dir, timing=timing)
    return short.duration_s / timing['run_wall_s']


@dataclass(frozen=True)
class WarmUp:
    """
    What a warm-up at a pace measured (module docstring).

    :param pace: its pace (simulated s per wall s).
    :param duration_s: its simulated duration (s).
    :param verdict: whether it kept its pace (platoon_ros.core.pacing).
    :param late: its controls after its start that missed their period (the plant's
        ``late_controls``, those of its status of period ``since`` left out).
    :param controls: its controls after its start: periods from ``since`` times vehicles.
    :param held_periods: its followers' periods after their start that held a predecessor
        control, less those of ``platoon sim`` of the warm-up (its links' losses).
    :param follower_periods: its followers' periods after their start (each from its first status
        at or after the settle to its last).
    :param since: the period the plant's counts start at (0: the whole warm-up).
    """

    pace: float
    duration_s: float
    verdict: PaceVerdict
    late: int
    controls: int
    held_periods: int = 0
    follower_periods: int = 0
    since: int = 0

    @property
    def held(self) -> bool:
        """Whether not INVALID, nor more late controls or held periods than allowed."""
        return (not self.verdict.invalid and self.late <= WARMUP_LATE_SHARE * self.controls
                and self.held_periods <= WARMUP_HELD_SHARE * self.follower_periods)

    def next_pace(self):
        """Return the pace to try after this one did not hold, or None: none lower to try."""
        lower = stepped(BACKOFF * self.pace)
        return lower if lower < self.pace else None

    def line(self) -> str:
        """Return its stdout line: what ran, what it measured."""
        return (f'pace: warm-up at {self.pace:g} (realtime, {self.duration_s:g} s): '
                f'{"held" if self.held else "did not hold"}: {self.verdict.line()}; '
                f'{f"after its start (from period {self.since}), " if self.since else ""}'
                f'{self.late} of {self.controls} controls late, {self.held_periods} of '
                f'{self.follower_periods} follower periods held')


def warm_up(scenario, containers, run_dir, pace):
    """Return the :class:`WarmUp` of ``scenario``'s plan at ``pace`` (as :func:`calibrate`)."""
    period_s = scenario.control_period_s
    periods = max(WARMUP_PERIODS, math.ceil(WARMUP_WALL_S * pace / period_s - 1e-9))
    short = scenario.with_duration(min(scenario.duration_s, periods * period_s))
    statuses, settled = {}, {}
    result = _calibration_run(short, 'realtime', containers, run_dir, statuses=statuses,
                              pace=pace, settled=(round(SLIP_SETTLE_S / period_s), settled))
    verdict = pace_verdict(statuses, period_s)
    if verdict is None:
        raise GraphError(f'pace: the warm-up at pace {pace:g} ended without the pace verdict '
                         "of the plant's final status")
    n = short.n_vehicles
    late = sum(run_health(statuses, n).missed.values())
    start = settled.get(PLANT_STATUS)  # none in a warm-up shorter than its settle: all judged
    since = int(start['period']) if start else 0
    if start:
        late -= sum(run_health({PLANT_STATUS: start}, n).missed.values())
    held, follower_periods = _held_since(statuses, settled, n)
    return WarmUp(pace, short.duration_s, verdict, late, (len(result.t) - 1 - since) * n,
                  max(0, held - _held_offline(short)), follower_periods, since)


def _held_since(statuses, settled, n_vehicles):
    """
    Return (periods held, periods) of the followers from their settled statuses to their last.

    A follower without a settled status (a warm-up shorter than its settle) counts from period 0.
    """
    held = periods = 0
    for k in range(1, n_vehicles):
        name = VEHICLE_STATUS.format(k=k)
        last, first = statuses.get(name, {}), settled.get(name, {})
        held += (run_health({name: last}, n_vehicles).held.get(k, 0)
                 - run_health({name: first}, n_vehicles).held.get(k, 0))
        periods += max(0, int(last.get('period', 0)) - int(first.get('period', 0)))
    return held, periods


def _held_offline(scenario):
    """Return how many periods ``platoon sim`` of ``scenario`` held a predecessor control."""
    sources = simulate_sampled(scenario).extra.get('link_sources', [])
    return sum(counts.get(HELD, 0) for counts in sources)


def search(first, scenario, containers, run_dir, say):
    """Return the warm-ups from pace ``first`` down (module docstring): the last held, or none."""
    warm_ups, pace = [], first
    while pace is not None and len(warm_ups) < WARMUPS:
        warm_ups.append(warm_up(scenario, containers, run_dir, pace))
        say(warm_ups[-1].line())
        pace = None if warm_ups[-1].held else warm_ups[-1].next_pace()
    return warm_ups


def choose_pace(requested, force, scenario, containers, run_dir, say=print):
    """
    Return ``(pace, calibrated)`` of a realtime run: the pace to run at, the one that held or None.

    :param requested: ``auto`` or a pace in (0, 1].
    :param force: run at ``requested`` without the calibration.
    :param run_dir: the run's directory (the calibration's goes inside, :func:`calibrate`).
    :param say: where the calibration's lines go (one per run it made, then its outcome).
    :raises GraphError: no pace held, or an explicit pace did not, without ``force``.
    """
    if force:
        if requested == 'auto':
            raise GraphError('force_pace: expected an explicit pace to insist on, got auto')
        return requested, None
    factor = calibrate(scenario, containers, run_dir)
    first = pace_of_rate(factor)
    say(f'pace: calibration (lockstep, {min(scenario.duration_s, CALIBRATION_S):g} s): real-time '
        f'factor {factor:.2f}, so pace {first:g} to try first (margin {MARGIN:g})')
    if requested != 'auto' and requested > first:
        raise GraphError(f'pace {requested:g}: this machine holds pace {first:g} at most for this '
                         f'plan (lockstep real-time factor {factor:.2f}, margin {MARGIN:g}); run '
                         f'at --pace auto or at most {first:g}, or insist with {_FORCE}')
    tried = search(first if requested == 'auto' else requested, scenario, containers, run_dir,
                   say)
    measured = (f'lockstep real-time factor {factor:.2f}, warm-ups at '
                f'{", ".join(f"{w.pace:g}" for w in tried)}')
    if not tried[-1].held:
        raise GraphError(f'pace {requested if requested == "auto" else f"{requested:g}"}: this '
                         f'machine held none of the paces tried for this plan ({measured}); '
                         f'insist on one with {_FORCE}')
    held = tried[-1].pace
    say(f'pace: so this machine holds pace {held:g} for this plan ({measured})')
    if requested not in ('auto', held):
        raise GraphError(f'pace {requested:g}: this machine holds pace {held:g} for this plan '
                         f'({measured}); run at pace {held:g}, or insist with {_FORCE}')
    return held, held


def _calibration_run(scenario, mode, containers, run_dir, **options):
    """Return the result of ``scenario`` run quietly in ``run_dir``'s :data:`CALIBRATION_DIR`."""
    calibration_dir = run_dir / CALIBRATION_DIR
    result, _ = run_graph(scenario, mode, calibration_dir, containers=containers,
                          say=lambda line: None, **options)
    shutil.rmtree(calibration_dir, ignore_errors=True)
    return result

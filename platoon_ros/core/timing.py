"""
The time base of a run, shared by every node and the offline simulator.

The time mode, the control period, the communication delay theta the law compensates, the
convention for the time before the run (Section V) and the pace of a realtime run
(platoon_ros.core.pacing).

One declaration (:class:`Timing`, platoon_ros.core.fields) gives the scenario schema's checks, the
``mode``, ``control_period_s``, ``theta_s``, ``history`` and ``pace`` parameters of the nodes that
need them and their rows in docs/interfaces.md; :func:`delay_periods` is the one rule that theta is
a whole number of periods.
"""
from dataclasses import dataclass
import math

from platoon_ros.core.fields import setting
from platoon_ros.core.measurements import HISTORY_CONVENTIONS
from platoon_ros.core.pacing import check_pace

#: lockstep: sim time, the plant advances once every node has answered a period (/clock);
#: realtime: the wall clock, timers, the relays delaying in wall time.
MODES = ('lockstep', 'realtime')
#: The settings of a node that needs the clock but not theta (the plant, a relay).
CLOCK_KEYS = ('mode', 'control_period_s', 'pace')


def delay_periods(theta_s, period_s):
    """
    Return theta (s) in control periods of ``period_s`` (s).

    A whole number, or ValueError naming theta_s.
    """
    periods = int(round(theta_s / period_s))
    if abs(periods * period_s - theta_s) > 1e-9:
        raise ValueError(
            f'theta_s: expected a whole number of control periods ({period_s} s), got {theta_s}')
    return periods


#: The most control periods a run may have: 10^7 (28 h at 10 ms), past which its arrays do not fit.
MAX_PERIODS = 10_000_000


def duration_problem(duration_s, period_s):
    """
    Say what is wrong with a run of ``duration_s`` (s) at control period ``period_s`` (s), or None.

    It must be finite, at least one period and at most :data:`MAX_PERIODS` periods.
    """
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
        return f'expected a finite number > 0, got {duration_s!r}'
    if duration_s < period_s * (1.0 - 1e-9):
        return f'expected at least one control period ({period_s:g} s), got {duration_s:g}'
    if duration_s / period_s > MAX_PERIODS:
        return (f'expected at most {MAX_PERIODS} control periods ({MAX_PERIODS * period_s:g} s), '
                f'got {duration_s:g}')
    return None


@dataclass(frozen=True)
class Timing:
    """The time base of a run (module docstring)."""

    mode: str = setting(
        'lockstep', 'time mode of the graph: lockstep (sim time, /clock ticks) or realtime '
        '(the wall clock)', choices=MODES)
    control_period_s: float = setting(0.01, 'control period h (s)', above=0.0, maximum=1.0)
    theta_s: float = setting(
        0.0, 'communication delay theta the law compensates (s), a whole number of control '
        'periods', minimum=0.0)
    history: str = setting(
        'frozen', 'convention for t in (-theta, 0]: frozen (the initial measurements) or moving '
        '(the initial speeds driven back in time); platoon_ros.core.measurements',
        choices=HISTORY_CONVENTIONS)
    pace: float = setting(
        1.0, 'realtime: simulated seconds per wall second, 0 < pace <= 1 (1: the wall clock); '
        'every timing of the run runs at this pace (platoon_ros.core.pacing)', above=0.0,
        maximum=1.0)

    def __post_init__(self):
        delay_periods(self.theta_s, self.control_period_s)
        check_pace(self.pace)
        if self.pace != 1.0 and self.mode != 'realtime':
            raise ValueError(f'pace: expected 1 in {self.mode} mode (a pace is of realtime '
                             f'runs), got {self.pace!r}')

    @property
    def delay_periods(self):
        """Return theta in control periods."""
        return delay_periods(self.theta_s, self.control_period_s)

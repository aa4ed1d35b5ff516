"""
The realtime plant's rule for the controls it applies: late controls held, silent vehicles braked.

In realtime the plant (platoon_ros.nodes.plant) ticks on the wall clock and cannot wait for a
control. At the tick of period n it applies, per vehicle:

- the vehicle's control stamped with period n, if it came in time;
- otherwise the control it applied in the period before (the control is *late*, and counted;
  before period 0 the plant gives the control that holds the vehicle's initial speed);
- ``fail_safe_mps2`` (braking) instead, while the vehicle is *silent*: its newest control, of any
  period, is more than ``watchdog_s`` older than period n (its node died, hangs or lost its link).
  A fresh control ends the silence.

Controls of earlier periods than the tick's are of no use any more and are dropped.
"""
import numpy as np


class RealtimeControls:
    """
    The controls of each realtime period (module docstring), with the counts the plant reports.

    :param n_vehicles: vehicles of the run, leader included.
    :param period_s: control period (s).
    :param watchdog_s: how much older than the period a vehicle's newest control may be before it
        is silent (s, > 0).
    :param fail_safe_mps2: control applied to a silent vehicle (m/s^2, <= 0).
    """

    def __init__(self, n_vehicles: int, period_s: float, watchdog_s: float,
                 fail_safe_mps2: float) -> None:
        if not watchdog_s > 0.0:
            raise ValueError(f'watchdog_s: expected a duration > 0 s, got {watchdog_s!r}')
        if not fail_safe_mps2 <= 0.0:
            raise ValueError(
                f'fail_safe_mps2: expected a braking control <= 0 m/s^2, got {fail_safe_mps2!r}')
        self.period_s = float(period_s)
        self.watchdog_s = float(watchdog_s)
        self.fail_safe_mps2 = float(fail_safe_mps2)
        # periods applied without a fresh control
        self.late = np.zeros(n_vehicles, dtype=int)
        # period of each vehicle's newest control
        self.newest = np.full(n_vehicles, -1)
        self.silent = np.zeros(n_vehicles, dtype=bool)
        self.silent_periods = np.zeros(n_vehicles, dtype=int)  # periods braked by the watchdog
        # period -> vehicle -> control (m/s^2)
        self._pending: dict[int, dict[int, float]] = {}

    def offer(self, k: int, n: int, u_mps2: float, current_period: int) -> None:
        """Vehicle k's control of period n arrived while the plant stands at ``current_period``."""
        self.newest[k] = max(self.newest[k], n)
        if n >= current_period:
            self._pending.setdefault(n, {})[k] = u_mps2

    def controls(self, period: int, previous_mps2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """
        Return the controls to apply at ``period`` and the vehicles whose silence changed.

        The controls to apply at ``period`` (m/s^2, per vehicle) and the mask of the vehicles whose
        silence began or ended at this period.

        :param previous_mps2: the controls applied in the period before (held for late vehicles).
        """
        received = self._pending.pop(period, {})
        for old in [p for p in self._pending if p < period]:
            del self._pending[old]
        u = np.array(previous_mps2, dtype=float)
        for k in range(u.size):
            if k in received:
                u[k] = received[k]
            else:
                self.late[k] += 1
        silent = (period - self.newest) * self.period_s > self.watchdog_s
        changed = silent != self.silent
        self.silent = silent
        self.silent_periods += silent
        u[silent] = self.fail_safe_mps2
        return u, changed

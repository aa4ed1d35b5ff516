"""
On-board sensors: relative LIDAR (gap in m, relative speed in m/s) and speedometer (m/s).

Readings are the true values plus optional zero-mean Gaussian noise drawn from a generator seeded
by the scenario, one draw per vehicle and period in a fixed order, so the plant node and the
offline simulator produce the same noisy readings for the same seed.

The LIDAR gap travels as ``sensor_msgs/Range.range``, a float32: the gap reading is rounded to
float32 here too (a resolution of about 1e-6 m at 10 m), so the offline simulator sees exactly what
a vehicle node receives. Speeds travel as float64.
"""
from dataclasses import dataclass

import numpy as np

from platoon_ros.core.fields import setting


def lidar_range(gaps_m):
    """Gap readings at the LIDAR message's float32 resolution (m), as float64."""
    return np.asarray(gaps_m, dtype=np.float32).astype(np.float64)


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviations of the reading noise: gap (m), relative speed (m/s), speed (m/s)."""

    gap_std_m: float = setting(0.0, 'LIDAR gap noise std (m)', minimum=0.0)
    rel_speed_std_mps: float = setting(0.0, 'LIDAR relative-speed noise std (m/s)', minimum=0.0)
    speed_std_mps: float = setting(0.0, 'speedometer noise std (m/s)', minimum=0.0)

    @property
    def enabled(self):
        """Return True if any standard deviation is positive."""
        return self.gap_std_m > 0.0 or self.rel_speed_std_mps > 0.0 or self.speed_std_mps > 0.0


class Sensors:
    """Turns true gaps, relative speeds and speeds into readings, with seeded noise."""

    def __init__(self, noise, seed):
        """
        Create the sensors.

        :param noise: SensorNoise.
        :param seed: seed of the noise generator (int).
        """
        self.noise = noise
        self._rng = np.random.default_rng(seed)

    def read(self, gaps_m, rel_speeds_mps, speeds_mps):
        """
        Read ``(gap, rel_speed, speed)`` of one period.

        Gaps and relative speeds are the followers' (n), speeds every vehicle's (n + 1).
        """
        if not self.noise.enabled:
            return lidar_range(gaps_m), rel_speeds_mps, speeds_mps
        n = gaps_m.shape[0]
        draw = self._rng.standard_normal(3 * n + 1)
        return (lidar_range(gaps_m + self.noise.gap_std_m * draw[:n]),
                rel_speeds_mps + self.noise.rel_speed_std_mps * draw[n:2 * n],
                speeds_mps + self.noise.speed_std_mps * draw[2 * n:])

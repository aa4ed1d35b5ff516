"""
The physical world of a run, one control period at a time.

The plant (platoon_ros.core.plant), the lane with its events (platoon_ros.core.lane), the sensors
(platoon_ros.core.sensors), the actuator saturation and collisions.

The plant node and the offline simulator (platoon_ros.core.simulator.SampledDataLoop) both step a
:class:`World`, so the plant's rule is written once. Per period ``n`` it gives

- :meth:`World.readings`: the sensor readings of ``t_n`` (one noise draw per period), which the
  node publishes to the vehicles in the lane (:attr:`World.in_lane`) and the simulator feeds to
  its controllers;
- :attr:`World.in_lane`: the vehicles whose controls period ``n`` needs; :meth:`World.controls`
  turns the controls received so far into the control vector once every one of them is in (0 for
  a vehicle outside the lane);
- :meth:`World.step`: the controls through the actuator limits, the saturation bookkeeping, one
  period integrated, the lane events of ``n + 1`` applied, the true readings and the collision
  check of ``n + 1``, and (``keep_truth``) the ground-truth row of ``n``.

Saturation: a vehicle is reported saturated if its commanded control was clipped in a period it
drove in the lane; a vehicle outside the lane computes no control, and leaving the lane does not
erase an earlier saturation.
"""
from typing import NamedTuple

import numpy as np
from platoon_ros.core.lane import apply_events, Lane, true_readings
from platoon_ros.core.plant import Plant
from platoon_ros.core.sensors import SensorNoise, Sensors


class Collision(NamedTuple):
    """A follower that reached its lane predecessor (gap <= 0) at ``t_s`` (s)."""

    t_s: float
    follower: int


class World:
    """Plant, lane, sensors, saturation and collision detection of a run, period by period."""

    def __init__(self, y0_m, v0_mps, model, limits, period_s, substeps=1, actuation_lag_s=0.0,
                 noise=SensorNoise(), seed=0, lane=None, keep_truth=False):
        """
        Create the world.

        :param y0_m: initial positions (m), leader first.
        :param v0_mps: initial speeds (m/s).
        :param model: VehicleModel with one gamma and drag per vehicle.
        :param limits: ActuatorLimits.
        :param period_s: control period (s).
        :param substeps: RK4 steps per control period (>= 1).
        :param actuation_lag_s: first-order actuation lag tau (s, >= 0; 0: none).
        :param noise: SensorNoise of the readings.
        :param seed: seed of the sensor noise (int).
        :param lane: a :class:`~platoon_ros.core.lane.Lane` (vehicles outside it, events), or None:
            every vehicle in index order for the whole run.
        :param keep_truth: keep the ground-truth row of every period (:meth:`truth`).
        """
        self.plant = Plant(y0_m, v0_mps, model, limits, substeps, actuation_lag_s)
        self.sensors = Sensors(noise, seed)
        self.period_s = float(period_s)
        self.lane = lane
        self.period = 0
        n = self.plant.y.shape[0]
        self.saturated = np.zeros(n, dtype=bool)
        self.collision = None
        self._everyone = np.ones(n, dtype=bool)
        self._moving = None if lane is None else lane.in_lane()
        self._truth = {'t': [], 'y': [], 'v': [], 'u': [], 'u_applied': []} if keep_truth else None
        self._update()

    @classmethod
    def from_scenario(cls, scenario, keep_truth=False):
        """Return the world of ``scenario`` at t = 0 (platoon_ros.core.scenario.Scenario)."""
        lane = Lane(scenario.n_vehicles, scenario.outside,
                    scenario.events) if scenario.has_lane_events else None
        return cls(scenario.initial_positions_m(), scenario.initial_speeds_mps, scenario.model,
                   scenario.limits, scenario.control_period_s, scenario.integration_substeps,
                   scenario.actuation_lag_s, scenario.sensors, scenario.seed, lane, keep_truth)

    @property
    def t_s(self):
        """Time of the current period (s)."""
        return self.period * self.period_s

    @property
    def in_lane(self):
        """
        Mask of the vehicles in the lane this period, leader first.

        Those whose controls it needs and that get readings (every vehicle without a lane).
        """
        return self._everyone if self._moving is None else self._moving

    def readings(self):
        """
        Return the sensor readings of the current period.

        ``(gaps, rel_speeds, speeds)`` (m, m/s, m/s): followers 1..n to their lane predecessors
        (NaN outside the lane), every vehicle's speed. Draws the period's noise: call it once per
        period.
        """
        return self.sensors.read(self.true_gaps_m, self.true_rel_speeds_mps, self.plant.v)

    def cruise_controls(self):
        """
        Return the controls that hold every vehicle's current speed (m/s^2): ``-f_k(v_k)``.

        What the vehicles applied before period 0 (they cruise at their initial speeds), which the
        realtime plant holds for a vehicle whose control misses period 0 (core.watchdog). 0 for a
        vehicle outside the lane (it stands).
        """
        return np.where(self.in_lane, self.plant.cruise_controls(), 0.0)

    def controls(self, received):
        """
        Return the control vector of the current period (m/s^2), or None.

        The control vector of the current period (m/s^2) from ``received`` (vehicle -> control)
        once it holds every vehicle in the lane, 0 for the others; None while one is missing.
        """
        inside = self.in_lane
        if len(received) < np.count_nonzero(inside):
            return None
        u = np.zeros(inside.shape[0])
        for k, value in received.items():
            if inside[k]:
                u[k] = value
        return u

    def step(self, u):
        """
        Apply the commanded controls ``u`` and integrate one period.

        Apply the commanded controls ``u`` (m/s^2, every vehicle) through the actuator limits and
        integrate one period; then apply the lane events of the new period and look for a
        collision.

        :returns: ``(applied, events)``: the applied controls (m/s^2) and the lane events of the
            new period as :meth:`~platoon_ros.core.lane.Lane.due` gives them.
        """
        applied, saturated = self.plant.apply_limits(u)
        self.saturated |= saturated if self._moving is None else saturated & self._moving
        if self._truth is not None:
            self._record(u, applied)
        self.plant.step(applied, self.period_s, self._moving)
        self.period += 1
        events = []
        if self.lane is not None:
            events = apply_events(self.lane, self.plant, self.period)
            if events:
                self._moving = self.lane.in_lane()
        self._update()
        return applied, events

    def _update(self):
        """
        Compute the true readings of the current period and check for a collision.

        True readings of the current period and the collision check (a gap <= 0 in the lane).
        """
        self.true_gaps_m, self.true_rel_speeds_mps = true_readings(self.plant, self.lane)
        # NaN: outside the lane
        if self.collision is None and np.fmin.reduce(self.true_gaps_m) <= 0.0:
            self.collision = Collision(self.t_s, int(np.nanargmin(self.true_gaps_m)) + 1)

    def _record(self, u, applied):
        truth = self._truth
        truth['t'].append(self.t_s)
        truth['y'].append(self.plant.y.copy())
        truth['v'].append(self.plant.v.copy())
        truth['u'].append(np.array(u, dtype=float))
        truth['u_applied'].append(applied)

    def truth(self):
        """
        Return the ground truth kept so far (``keep_truth``).

        With the current state as its last row (controls NaN: the run ends here): ``t`` (s), ``y``
        (m), ``v`` (m/s), ``u`` commanded and ``u_applied`` (m/s^2), one row per period, as arrays.
        """
        n = self.plant.y.shape[0]
        rows = {key: list(values) for key, values in self._truth.items()}
        rows['t'].append(self.t_s)
        rows['y'].append(self.plant.y.copy())
        rows['v'].append(self.plant.v.copy())
        rows['u'].append(np.full(n, np.nan))
        rows['u_applied'].append(np.full(n, np.nan))
        return {key: np.array(values) for key, values in rows.items()}

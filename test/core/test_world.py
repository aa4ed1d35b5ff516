"""
The world of a run (platoon_ros.core.world).

Lockstep completeness, saturation bookkeeping with lane events, collisions, the ground-truth rows.
"""
import numpy as np
from platoon_ros.core.lane import Lane, LaneEvent, LEAVE
from platoon_ros.core.plant import ActuatorLimits
from platoon_ros.core.vehicle_model import VehicleModel
from platoon_ros.core.world import World

PERIOD_S = 0.01


def three_vehicles(lane=None, keep_truth=False):
    """Leader, vehicles 1 and 2 at 10 m/s, 10 m apart, controls limited to [-5, 5] m/s^2."""
    return World([0.0, -10.0, -20.0], [10.0] * 3, VehicleModel(np.zeros(3), np.zeros(3)),
                 ActuatorLimits(-5.0, 5.0), PERIOD_S, lane=lane, keep_truth=keep_truth)


def test_the_controls_of_a_period_are_complete_once_every_vehicle_in_the_lane_sent_one():
    world = three_vehicles(Lane(3, events=[LaneEvent(at_s=0.01, period=1, kind=LEAVE, vehicle=1)]))
    assert world.controls({0: 1.0, 2: 2.0}) is None
    assert list(world.controls({0: 1.0, 1: 3.0, 2: 2.0})) == [1.0, 3.0, 2.0]
    world.step(np.zeros(3))
    assert list(world.in_lane) == [True, False, True]
    assert list(world.controls({
        0: 1.0,
        2: 2.0
    })) == [1.0, 0.0, 2.0], 'vehicle 1 left: 0, not needed'
    gaps, rel, speeds = world.readings()
    assert np.isnan(gaps[0]) and gaps[1] == world.plant.y[0] - world.plant.y[2]


def test_the_cruise_controls_hold_every_speed_where_no_control_coasts_the_vehicles_down():
    # paper_baseline's vehicles at 10 m/s: f_k(v) = -(0.011 g + 0.463 * 10^2), about -46.4 m/s^2.
    model = VehicleModel(np.full(3, 0.011), np.full(3, 0.463))
    worlds = [World([0.0, -10.0, -20.0], [10.0] * 3, model, ActuatorLimits(-100.0, 100.0),
                    PERIOD_S) for _ in range(2)]
    cruise = worlds[0].cruise_controls()
    assert np.allclose(cruise, 0.011 * 9.81 + 0.463 * 100.0, rtol=1e-3)
    worlds[0].step(cruise)
    worlds[1].step(np.zeros(3))
    assert list(worlds[0].plant.v) == [10.0] * 3
    assert np.all(worlds[1].plant.v < 10.0 - 0.4), worlds[1].plant.v  # 10 ms of coasting
    outside = World([0.0, -10.0, -20.0], [10.0] * 3, model, ActuatorLimits(-100.0, 100.0),
                    PERIOD_S, lane=Lane(3, outside=[2]))
    assert outside.cruise_controls()[2] == 0.0 and outside.cruise_controls()[1] > 0.0


def test_a_vehicle_that_saturated_and_left_the_lane_stays_saturated():
    world = three_vehicles(Lane(3, events=[LaneEvent(at_s=0.02, period=2, kind=LEAVE, vehicle=1)]))
    applied, _ = world.step(np.array([0.0, -9.0, 0.0]))
    assert list(applied) == [0.0, -5.0, 0.0]
    world.step(np.zeros(3))
    assert list(world.in_lane) == [True, False, True]
    # outside the lane a command is not the vehicle's: not counted
    world.step(np.array([0.0, -9.0, 0.0]))
    assert list(world.saturated) == [False, True, False]


def test_a_command_clipped_outside_the_lane_is_not_saturation():
    world = three_vehicles(Lane(3, outside=[2]))
    world.step(np.array([0.0, 0.0, 50.0]))
    assert not world.saturated.any()


def test_a_collision_is_found_in_the_period_it_happens_and_named():
    world = World([0.0, -0.05], [0.0, 10.0], VehicleModel(np.zeros(2), np.zeros(2)),
                  ActuatorLimits(), PERIOD_S)
    assert world.collision is None
    world.step(np.zeros(2))
    assert world.collision == (PERIOD_S, 1)


def test_the_ground_truth_has_a_row_per_period_and_the_final_state():
    world = three_vehicles(keep_truth=True)
    for _ in range(3):
        world.step(np.array([9.0, 0.0, -1.0]))
    truth = world.truth()
    assert truth['t'].tolist() == [0.0, PERIOD_S, 2 * PERIOD_S, 3 * PERIOD_S]
    assert truth['y'].shape == (4, 3) and truth['y'][0].tolist() == [0.0, -10.0, -20.0]
    assert truth['u'][0].tolist() == [9.0, 0.0, -1.0
                                      ] and truth['u_applied'][0].tolist() == [5.0, 0.0, -1.0]
    assert np.isnan(truth['u'][-1]).all() and truth['v'][-1].tolist() == world.plant.v.tolist()

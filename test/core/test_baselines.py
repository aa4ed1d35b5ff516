"""
The comparison laws.

Their equations, the per-follower class against the simulator bit for bit, and the string-stability
behaviour the literature predicts.
"""
import math
from test.core.scenarios import shipped

import numpy as np
from platoon_ros.core import baselines as bl
from platoon_ros.core.follower import follower_law, LawConfig
from platoon_ros.core.metrics import string_gains
from platoon_ros.core.plant import Plant
from platoon_ros.core.sensors import Sensors
from platoon_ros.core.simulator import simulate_sampled
from platoon_ros.core.vehicle_model import resistance, VehicleModel
import pytest


def test_acc_is_rajamani_6_18_as_plexe_writes_it():
    gains = bl.AccGains(headway_s=1.5, lambda_per_s=0.1, standstill_m=2.0)
    gap, rel, v = 20.0, -0.5, 12.0
    plexe = -1.0 / 1.5 * ((v - (v + rel)) + 0.1 * (-gap + 1.5 * v + 2))
    assert bl.acc_acceleration(gap, rel, v, gains) == pytest.approx(plexe, rel=1e-14)
    # at the desired gap, matched speeds
    assert bl.acc_acceleration(2.0 + 1.5 * v, 0.0, v, gains) == 0.0


def test_path_alphas_with_plexe_defaults():
    assert bl.path_alphas(bl.PathGains()) == pytest.approx((0.5, 0.5, -0.3, -0.1, -0.04),
                                                           rel=1e-12)
    gains = bl.PathGains()
    # at the constant spacing, all speeds and accelerations equal: no correction beyond the
    # feed-forward
    assert bl.path_acceleration(5.0, 0.0, 11.0, 0.7, 0.7, 11.0, gains,
                                bl.path_alphas(gains)) == pytest.approx(0.7)


def test_ploeg_zero_order_hold_is_the_exact_filter_response():
    gains = bl.PloegGains()
    decay = bl.ploeg_decay(gains, 0.01)
    u = 0.0
    for _ in range(100):
        u = bl.ploeg_update(u, 2.0, decay)
    assert u == pytest.approx(2.0 * (1.0 - math.exp(-1.0 / gains.headway_s)), rel=1e-12)


def test_the_predecessor_acceleration_is_reconstructed_from_its_command_and_own_readings():
    model = VehicleModel(0.011, 0.463)
    accel, v = 0.8, 12.5
    u = bl.linearising_command(accel, v, model)
    assert u == pytest.approx(accel - resistance(v, model))
    assert bl.reconstructed_acceleration(u, bl.predecessor_speed(12.0, 0.5),
                                         model) == pytest.approx(accel, rel=1e-12)


def _followers(scenario):
    gamma, drag = scenario.model.gamma, scenario.model.drag
    followers = []
    for k in range(1, scenario.n_vehicles):
        config = LawConfig(VehicleModel(gamma[k], drag[k]), scenario.delay_periods,
                           scenario.control_period_s, scenario.history, scenario.controller,
                           leader_speed0_mps=scenario.initial_speeds_mps[0])
        follower = follower_law(config)
        for role in follower.MODELS:
            j = k - 1 if role == 'predecessor' else 0
            follower.set_model(role, VehicleModel(gamma[j], drag[j]))
        followers.append(follower)
    return followers


def chained_controls(scenario):
    """
    Every vehicle's command, period by period.

    From one comparison-law object per follower fed as a vehicle node is: the predecessor's command
    (and for path the leader's command and speed) keyed by the period it was computed in, the
    follower using the samples of period n - m.
    """
    plant = Plant(scenario.initial_positions_m(), scenario.initial_speeds_mps, scenario.model,
                  scenario.limits, scenario.integration_substeps, scenario.actuation_lag_s)
    sensors = Sensors(scenario.sensors, scenario.seed)
    followers = _followers(scenario)
    law = scenario.controller.law
    controls = []
    for n in range(int(round(scenario.duration_s / scenario.control_period_s)) + 1):
        gaps, rel, speeds = sensors.read(plant.gaps(), plant.rel_speeds(), plant.v)
        u = [scenario.leader.control(n * scenario.control_period_s)]
        for k, follower in enumerate(followers, start=1):
            samples = {'predecessor': u[k - 1], 'leader_control': u[0], 'leader_speed': speeds[0]}
            for link in follower.LINKS:
                assert follower.add_sample(link, n, samples[link]) is None
            assert follower.missing(n) == ()
            u.append(follower.control(n, gaps[k - 1], rel[k - 1], speeds[k]).u)
        controls.append(u)
        plant.step(plant.apply_limits(np.array(u))[0], scenario.control_period_s)
    if law != 'acc':
        assert all(f.counts['held'] == 0 and f.counts['received'] > 0 for f in followers)
    return np.array(controls), followers


SINUSOID = {'profile': 'sinusoid', 'torque_nm': 15.0, 'amplitude_nm': 3.0, 'frequency_hz': 0.2}
CASES = [(law, theta, extra) for law in ('acc', 'ploeg', 'path') for theta, extra in (
    (0.0, {}),
    (0.2, {}),
    (0.05, {'history': 'frozen', 'plant': {'actuation_lag_s': 0.3},
            'sensors': {'gap_std_m': 0.01, 'rel_speed_std_mps': 0.01, 'speed_std_mps': 0.01}}),
)]


@pytest.mark.parametrize('law,theta,extra', CASES,
                         ids=[f'{c[0]}-theta{c[1]}-{len(c[2])}' for c in CASES])
def test_a_chain_of_followers_computes_the_simulators_controls_bit_for_bit(law, theta, extra):
    scenario = shipped('compare_base', controller={'law': law}, theta_s=theta, duration_s=4.0,
                       leader=SINUSOID, vehicles__gamma=[0.003, 0.007, 0.011, 0.015, 0.019, 0.023],
                       vehicles__drag=[0.3, 0.4, 0.45, 0.5, 0.6, 0.7], **extra)
    chained, followers = chained_controls(scenario)
    simulated = simulate_sampled(scenario)
    assert not simulated.collision and simulated.u.shape == chained.shape
    assert np.array_equal(chained, simulated.u)
    assert np.ptp(simulated.u[:, 1:] + resistance(simulated.v[:, 1:],
                                                  scenario.follower_models()[0])) > 0.05
    if theta > 0 and law != 'acc':
        assert followers[0].counts['history'] == scenario.delay_periods
    if law == 'path':
        assert followers[-1].leader_counts['held'] == 0
        assert followers[-1].leader_counts['history'] == scenario.delay_periods


def test_a_follower_holds_a_missing_sample_and_refuses_to_run_blind():
    scenario = shipped('compare_base', controller={'law': 'ploeg'}, theta_s=0.02)
    follower = _followers(scenario)[0]
    follower.predecessor = None
    assert not follower.models_known()
    with pytest.raises(RuntimeError, match='predecessor model'):
        follower.control(0, 11.0, 0.0, 10.0)
    follower = _followers(scenario)[0]
    for n in range(4):
        if n != 2:
            follower.add_sample('predecessor', n, 50.0 + n)
    modes = []
    for n in range(5):
        assert follower.missing(n) == (() if n != 4 else ('predecessor',))
        control = follower.control(n, 11.0, 0.0, 10.0)
        assert math.isnan(control.u_local) and control.z == 11.0 and math.isfinite(control.accel)
        modes.append(control.mode)
    assert follower.counts == {
        'received': 2,
        'history': 2,
        'held': 1,
        'non_finite': 0,
        'off_grid': 0,
        'stale': 0,
        'duplicate': 0,
        'ahead': 0
    }
    assert modes == ['cooperative'] * 4 + ['holding'
                                           ] and follower.status().values['predecessor_held'] == 1
    with pytest.raises(ValueError, match='role'):
        follower.set_model('leader', VehicleModel(0.0, 0.0))


def test_acc_needs_no_link_and_no_model():
    scenario = shipped('compare_base', controller={'law': 'acc'})
    follower = _followers(scenario)[0]
    assert (follower.LINKS, follower.MODELS, follower.models_known(),
            follower.missing(0)) == ((), (), True, ())
    control = follower.control(0, 11.0, 0.5, 10.0)
    assert control.source == 'no_link' and control.mode == 'cooperative'
    assert control.accel == bl.acc_acceleration(11.0, 0.5, 10.0, scenario.controller.acc)
    assert follower.status(
    ).message == 'controller acc' and 'predecessor_received' not in follower.status().values


def test_bad_samples_are_rejected_and_counted_as_for_the_papers_law():
    """
    Check that the checks of core/inputs.py LinkSamples.

    On the predecessor link and on both leader links.
    """
    scenario = shipped('compare_base', controller={'law': 'path'}, theta_s=0.02)
    follower = _followers(scenario)[0]
    assert follower.add_sample('predecessor', 0, math.nan) == 'non_finite'
    assert follower.add_sample('predecessor', None, 1.0) == 'off_grid'
    assert follower.add_sample('predecessor', 10**6, 1.0) == 'ahead'
    assert follower.add_sample('predecessor', 0, 1.0) is None
    assert follower.add_sample('predecessor', 0, 2.0) == 'duplicate'
    assert follower.add_sample('leader_control', 0, 0.5) is None
    assert follower.add_sample('leader_speed', 0, math.inf) == 'non_finite'
    assert follower.add_sample('leader_control', 0, 0.5) == 'duplicate'
    assert follower.add_sample('leader_speed', 0, 10.0) is None
    for n in range(3):
        follower.control(n, 11.0, 0.0, 10.0)
    assert follower.add_sample('predecessor', 0, 1.0) == 'stale'
    counts = follower.counts
    assert (counts['non_finite'], counts['off_grid'], counts['ahead'], counts['duplicate'],
            counts['stale']) == \
        (1, 1, 1, 1, 1)
    assert counts['history'] == 2 and counts['received'] == 1
    assert follower.leader_counts['non_finite'] == 1 and follower.leader_counts['duplicate'] == 1
    assert follower.leader_counts['received'] == 1 and follower.missing(3) == ('predecessor',
                                                                               'leader_control',
                                                                               'leader_speed')
    blind = _followers(scenario)[0]
    blind.leader = None
    with pytest.raises(RuntimeError, match='leader model'):
        blind.control(0, 11.0, 0.0, 10.0)


def _peak_gains(scenario, after_s):
    result = simulate_sampled(scenario)
    assert not result.collision
    errors = bl.spacing_error(scenario.controller, result.z_reg, result.v[:, 1:],
                              scenario.equilibrium_gap_m)
    _, peak = string_gains(errors[result.t >= after_s], scenario.control_period_s)
    return peak, np.max(np.abs(errors[result.t >= after_s]), axis=0)


def test_ploeg_with_plexe_gains_is_string_stable_without_delay_and_loses_it_with_half_a_second():
    """
    Ploeg's loop on a double integrator (the feedback-linearised car, no lag).

    Spacing errors propagate with ``Gamma(s) = (K(s) + s^2 e^{-theta s}) / ((1 + h s)(s^2 +
    K(s)))``, ``K = kp + kd s``. At theta = 0 it is ``1 / (1 + h s)``, below 1 at every frequency;
    at the leader's 0.2 Hz |Gamma| rises with theta through 1 at theta = 0.30 s (0.847 at 0, 1.089
    at 0.5 s; over all frequencies the bound is lost above theta = 0.086 s, near 0.08 Hz).
    """
    car = {
        'leader': {
            **SINUSOID, 'torque_nm': 0.0356,
            'amplitude_nm': 0.35
        },
        'duration_s': 40.0,
        'controller': {
            'law': 'ploeg'
        }
    }
    stable, _ = _peak_gains(shipped('compare_car', **car), after_s=15.0)
    assert np.all(stable <= 1.0 + 1e-3) and np.all(stable > 0.8)
    unstable, peaks = _peak_gains(shipped('compare_car', theta_s=0.5, **car), after_s=15.0)
    assert np.all(unstable > 1.05)
    assert np.all(np.diff(peaks) > 0.0)
    s = 2j * np.pi * 0.2
    gamma = abs(
        (0.2 + 0.7 * s + s * s * np.exp(-0.5 * s)) / ((1 + 0.5 * s) * (s * s + 0.2 + 0.7 * s)))
    assert unstable == pytest.approx(gamma, abs=0.03)


def test_acc_with_a_headway_below_twice_the_lag_amplifies_spacing_errors_along_the_string():
    """
    Rajamani sec. 5.5.

    With a lag tau, ``delta_i / delta_{i-1} = (s + lambda) / (h tau s^3 + h s^2 + (1 + lambda h) s
    + lambda)``, string stable only for h >= 2 tau. h = 0.3 s, tau = 0.5 s: |Gamma| = 1.18 at 0.2
    Hz; h = 1.2 s >= 1 s keeps every gain below 1.
    """
    car = {'leader': {**SINUSOID, 'torque_nm': 0.0356, 'amplitude_nm': 0.35}, 'duration_s': 40.0}
    short, peaks = _peak_gains(shipped('compare_car_short_headway', controller__law='acc', **car),
                               after_s=20.0)
    assert np.all(short > 1.1) and np.all(np.diff(peaks) > 0.0) and peaks[-1] > 1.5 * peaks[0]
    long_h, _ = _peak_gains(
        shipped('compare_car_short_headway', controller={
            'law': 'acc',
            'acc': {
                'headway_s': 1.2
            }
        }, **car), after_s=20.0)
    assert np.all(long_h < 1.0)


@pytest.mark.parametrize('count', [6, 20, 50])
@pytest.mark.parametrize('theta', [0.0, 0.2])
def test_the_papers_errors_do_not_depend_on_the_position_in_the_string(count, theta):
    """
    Check that the paper's errors do not depend on the position in the string.

    From the equilibrium start each follower's regulated gap stays at the potential's minimum
    whatever the leader does and however long the string (decoupling, Section IV-V): the regulated
    gap of the true positions, with theta too (the law's own trapezoid estimate of it is 2.3e-5 m
    off, the same for every follower).
    """
    scenario = shipped('compare_base', vehicles__count=count, theta_s=theta, duration_s=25.0,
                       leader=SINUSOID)
    result = simulate_sampled(scenario, record_every=10)
    assert not result.collision and not result.saturated.any()
    assert np.ptp(result.v[:, 0]) > 1.5
    errors = bl.spacing_error(scenario.controller, result.z_reg, result.v[:, 1:],
                              scenario.equilibrium_gap_m)
    peaks = np.max(np.abs(errors), axis=0)
    assert np.max(peaks) < 1e-8
    assert np.ptp(peaks) < 1e-9

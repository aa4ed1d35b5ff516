"""Lemma 1 and Theorem 1 (A) as properties of delay-free trajectories."""
from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
from platoon_ros.core.lyapunov import local_lyapunov, lyapunov_rate, lyapunov_rate_bound
from platoon_ros.core.scenario import scenario_from_dict
from platoon_ros.core.simulator import simulate_continuous
from platoon_ros.core.vehicle_model import lipschitz_constant, VehicleModel
from scipy.integrate import cumulative_simpson


@st.composite
def two_vehicle_strings(draw):
    drag = [draw(st.floats(0.2, 0.8)), draw(st.floats(0.2, 0.8))]
    gamma = [draw(st.floats(0.0, 0.03)), draw(st.floats(0.0, 0.03))]
    alpha = lipschitz_constant(drag[0], 60.0)
    return {
        'name': 'lyapunov_property',
        'duration_s': 4.0,
        'control_period_s': 0.01,
        'vehicles': {
            'count': 2,
            'gamma': gamma,
            'drag': drag,
            'initial_gap_m': draw(st.floats(1.0, 40.0)),
            'initial_speed_mps': [draw(st.floats(2.0, 30.0)),
                                  draw(st.floats(2.0, 30.0))]
        },
        'limits': {
            'u_min_mps2': -1e9,
            'u_max_mps2': 1e9,
            'allow_reverse': True
        },
        'follower': {
            'beta': alpha + draw(st.floats(1.0, 150.0)),
            'v_max_mps': 60.0
        },
        'leader': {
            'profile': 'sinusoid',
            'torque_nm': draw(st.floats(5.0, 30.0)),
            'amplitude_nm': draw(st.floats(0.0, 10.0)),
            'frequency_hz': draw(st.floats(0.05, 2.0))
        },
    }


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(two_vehicle_strings())
def test_local_lyapunov_function_never_increases_and_obeys_the_bound(raw):
    scenario = scenario_from_dict(raw)
    result = simulate_continuous(scenario, sample_period_s=0.0005, rtol=1e-11, atol=1e-11)
    assert not result.collision
    z, z_v = result.gaps_m[:, 0], result.rel_speeds_mps[:, 0]
    assert np.all(np.abs(result.v) <= scenario.v_max_mps)
    lyap = local_lyapunov(z, z_v, scenario.gains.sigma, scenario.gains.potential_c)
    scale = max(1.0, float(np.max(np.abs(lyap))))
    assert np.all(np.diff(lyap) <= 1e-8 * scale), 'L_k increased along a delay-free trajectory'
    leader = VehicleModel(scenario.model.gamma[0], scenario.model.drag[0])
    beta = scenario.gains.beta[0]
    rate = lyapunov_rate(result.v[:, 0], result.v[:, 1], beta, leader)
    bound = lyapunov_rate_bound(z_v, scenario.alphas()[0], beta)
    assert np.all(rate <= bound + 1e-9)
    # Lemma 1 is the actual rate: its integral along the trajectory is the change of L_k.
    change = cumulative_simpson(rate, x=result.t, initial=0.0)
    assert np.allclose(lyap - lyap[0], change, rtol=0.0,
                       atol=2e-3 * max(1.0, abs(lyap[-1] - lyap[0])))

"""
The law interface.

Every law class has its members, the table builds each law from one config, and each reports what
applies to it (NaN otherwise).
"""
from dataclasses import replace
import math

from platoon_ros.core.baselines import ControllerConfig, LAWS
from platoon_ros.core.follower import follower_law, FOLLOWER_LAWS, FollowerOptions, LawConfig
from platoon_ros.core.law import Control, LINKS, MODELS, VehicleLaw
from platoon_ros.core.leader import Leader, LeaderProfile
from platoon_ros.core.vehicle_model import VehicleModel
import pytest

MEMBERS = [name for name in dir(VehicleLaw) if not name.startswith('_')] + list(
    VehicleLaw.__annotations__)
MODEL = VehicleModel(0.011, 0.463)


def laws():
    config = LawConfig(MODEL, 2, 0.01, 'moving', leader_speed0_mps=10.0)
    built = {
        law: follower_law(replace(config, controller=ControllerConfig(law=law)))
        for law in LAWS
    }
    return {**built, 'leader': Leader(LeaderProfile('constant', 1.8, 0.5, torque_nm=20.0), 0.01)}


def test_the_table_has_every_law_and_each_has_the_interface():
    assert tuple(FOLLOWER_LAWS) == LAWS
    for name, law in laws().items():
        missing = [member for member in MEMBERS if not hasattr(law, member)]
        assert not missing, (name, missing)
        assert set(law.LINKS) <= set(LINKS) and set(law.MODELS) <= set(MODELS)
        assert law.LANE_EVENTS == (name == 'paper') and (hasattr(law, 'retarget')
                                                         == law.LANE_EVENTS)


@pytest.mark.parametrize('name', [*LAWS, 'leader'])
def test_a_period_gives_a_control_with_what_applies(name):
    law = laws()[name]
    for role in law.MODELS:
        law.set_model(role, MODEL)
    assert law.models_known()
    readings = {'gap': 12.0, 'rate': 0.1, 'speed': 10.0}
    control = law.control(0, *[readings[key] for key in law.READINGS])
    assert isinstance(control, Control) and math.isfinite(control.u)
    assert math.isfinite(control.u_local) == (name == 'paper')
    assert math.isfinite(control.accel) == (name not in ('paper', 'leader'))
    assert math.isfinite(control.z) == (name != 'leader')
    assert control.source == ('history' if law.LINKS else 'no_link') and control.mode == law.mode
    status = law.status()
    assert status.message and not status.problems
    if name == 'leader':
        assert control.u == pytest.approx(72.0) and status.message == 'leader, profile constant'


def test_the_papers_law_refuses_a_predecessor_only_when_theorem_1_fails_and_is_checked():
    config = LawConfig(MODEL, 0, 0.01, 'frozen')
    strict = follower_law(config)
    assert strict.refusal(VehicleModel(0.0, 0.1)) is None
    # alpha = 2 * 1.0 * 60 = 120 >= beta = 100
    assert 'Theorem 1' in strict.refusal(VehicleModel(0.0, 1.0))
    lax = follower_law(
        LawConfig(MODEL, 0, 0.01, 'frozen', options=FollowerOptions(allow_beta_below_alpha=True)))
    assert lax.refusal(VehicleModel(0.0, 1.0)) is None
    assert follower_law(LawConfig(MODEL, 0, 0.01, 'frozen',
                                  controller=ControllerConfig(law='acc'))).refusal(
                                      VehicleModel(0.0, 1.0)) is None

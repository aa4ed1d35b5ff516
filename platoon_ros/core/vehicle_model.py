"""
Longitudinal vehicle model of Section VI: ``y' = v``, ``v' = f_k(v) + u``.

``gamma`` is the tyre rolling-resistance coefficient (dimensionless) and ``drag`` the air-drag
constant (1/m, acceleration per squared speed). The input ``u`` (m/s^2) is ``(eta/R) * w`` with the
engine torque ``w`` (N m), gear ratio ``eta`` and wheel radius ``R`` (m): ``u = 3.6 * w`` for the
paper's eta = 1.8, R = 0.5 m.
"""
from dataclasses import dataclass

import numpy as np

from platoon_ros.core.fields import setting

GRAVITY_MPS2 = 9.81


@dataclass(frozen=True)
class VehicleConstants:
    """
    One vehicle's constants of ``f_k`` as settings.

    They are its node's parameters; the plant's per-vehicle lists take these defaults.
    """

    gamma: float = setting(0.011, 'rolling-resistance coefficient gamma (-)', minimum=0.0,
                           maximum=10.0)
    drag: float = setting(0.463, 'air-drag constant (1/m)', minimum=0.0, maximum=100.0)


class VehicleModel:
    """
    Parameters of ``f_k``: ``gamma`` (rolling resistance, -) and ``drag`` (air drag, 1/m).

    The fields may be floats (one vehicle) or arrays (a string of vehicles). ``rolling_mps2`` is
    the rolling-resistance deceleration ``gamma*g`` (m/s^2), computed once.
    """

    def __init__(self, gamma, drag):
        self.gamma = gamma
        self.drag = drag
        self.rolling_mps2 = gamma * GRAVITY_MPS2

    def __repr__(self):
        return f'VehicleModel(gamma={self.gamma!r}, drag={self.drag!r})'


def resistance(v, model):
    """
    ``f_k(v) = -gamma*g - drag*v*|v|`` (m/s^2), eq. (daciaLucianB).

    The paper writes ``-drag*v^2``; ``v*|v|`` is the same for v >= 0 and keeps the drag opposing
    the motion if a vehicle ever reverses (NOTES.md).
    """
    return -(model.rolling_mps2 + model.drag * (v * np.abs(v)))


def lipschitz_constant(drag, v_max_mps):
    """
    ``alpha_k = 2*drag_k*v_max`` (1/s).

    ``f_k`` satisfies the Lipschitz-like condition (Lipsha) for speeds ``|v| <= v_max``. Theorem 1
    asks ``beta_k > alpha_{k-1}``.
    """
    return 2.0 * drag * v_max_mps


def torque_gain(gear_ratio, wheel_radius_m):
    """``eta / R`` (1/m): acceleration (m/s^2) per engine torque (N m) in eq. (daciaLucianB)."""
    return gear_ratio / wheel_radius_m

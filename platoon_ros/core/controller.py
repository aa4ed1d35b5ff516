"""
The follower control law of the paper, written once for the nodes and the offline simulator.

``u_k = u_{k-1}(t - theta) + u_k^l`` with the local component of eq. (FigureHelper)

    u_k^l = beta_k * z_v - grad_{y_k} V(||z||_sigma) - f_k(v_k) + f_{k-1}(v_k)

where ``z`` and ``z_v`` are the instantaneous gap and relative speed (eq. oursbis, theta = 0) or
the regulated measurements of Section V (eq. ours-del, built by
:class:`platoon_ros.core.measurements.MeasurementHistory`). Every term can be switched off for the
paper's ablations. ``beta`` (1/s) is the relative-speed gain, ``sigma`` the constant of the
sigma-norm and ``potential_c`` the constant ``c`` of the potential (100 in the paper).
"""
from dataclasses import dataclass

import numpy as np

from platoon_ros.core.fields import setting
from platoon_ros.core.potential import (equilibrium_gap, potential_constant_for_gap,
                                        potential_gradient)
from platoon_ros.core.vehicle_model import resistance


@dataclass(frozen=True)
class FollowerGains:
    """``beta`` (1/s, float or one per follower), ``sigma`` (> 0) and ``potential_c`` (> 0)."""

    beta: float = setting(100.0, 'relative-speed gain beta_k (1/s)', above=0.0)
    sigma: float = setting(1.0, 'constant of the sigma-norm (-)', above=0.0)
    potential_c: float = setting(100.0, 'constant c of the potential V(s) = ln(s^2) + c/s^2 (-)',
                                 above=0.0)


@dataclass(frozen=True)
class ControlTerms:
    """
    Which terms of the law are on (all but the printed sign by default).

    feedforward
        Add the predecessor's control ``u_{k-1}(t - theta)`` (off: Proposition 4's ablation).
    heterogeneity_compensation
        Add ``-f_k(v_k) + f_{k-1}(v_k)`` (off: the uncompensated heterogeneous case).
    delay_compensation
        Regulate the theta-shifted measurements of eq. (z-delayed); off, the law uses the
        instantaneous readings with the delayed ``u_{k-1}(t - theta)`` (the naive scheme).
    printed_potential_sign
        Use ``+ grad V`` as printed in eq. (ours-del). Wrong (NOTES.md): the string collides.
    """

    feedforward: bool = setting(True, "add the predecessor's control u_{k-1}(t - theta)")
    heterogeneity_compensation: bool = setting(True, 'add -f_k(v_k) + f_{k-1}(v_k)')
    delay_compensation: bool = setting(True,
                                       'regulate the theta-shifted measurements of Section V')
    printed_potential_sign: bool = setting(
        False, 'use + grad V as printed in eq. (ours-del): wrong, for the '
        'ablation')


def local_control(z, z_v, v, own, predecessor, gains, terms):
    """
    Local control ``u_k^l`` (m/s^2), eq. (FigureHelper) with the sign of NOTES.md.

    Parameters
    ----------
    z, z_v : float or ndarray
        Gap (m) and relative speed ``v_{k-1} - v_k`` (m/s) the law regulates: instantaneous, or
        the regulated measurements of eq. (z-delayed-equiv-bis).
    v : float or ndarray
        The follower's own speed ``v_k`` (m/s), from its speedometer.
    own, predecessor : VehicleModel
        Models of vehicle k and k-1 (``f_k`` and ``f_{k-1}``).
    gains : FollowerGains
        The follower's gains (``beta``, ``sigma``, the potential constant).
    terms : ControlTerms
        Which terms of the law are on (the ablations).

    """
    gradient = potential_gradient(z, gains.sigma, gains.potential_c)
    potential_term = gradient if terms.printed_potential_sign else -gradient
    u_local = gains.beta * z_v + potential_term
    if terms.heterogeneity_compensation:
        u_local = u_local + (resistance(v, predecessor) - resistance(v, own))
    return u_local


def follower_control(u_predecessor, u_local, terms):
    """
    ``u_k = u_{k-1}(t - theta) + u_k^l`` (m/s^2), eq. (oursbis) / (ours-del).

    Without feed-forward the predecessor's control is dropped: ``u_k = u_k^l``.
    """
    if terms.feedforward:
        return u_predecessor + u_local
    return u_local


def string_controls(u_leader, u_local, u_predecessor_delayed, terms):
    """
    Return the controls ``[u_0, u_1, ..., u_n]`` of a whole string for one control period.

    With ``u_predecessor_delayed`` None (theta = 0) each follower adds its own local control to
    its predecessor's control of the same period, in order from the leader: the additions are the
    same, in the same order, as :func:`follower_control` applied vehicle after vehicle, so the
    offline simulator and the chain of vehicle nodes agree to the bit. Otherwise
    ``u_predecessor_delayed[k-1]`` is ``u_{k-1}(t - theta)``.
    """
    if u_predecessor_delayed is None:
        if terms.feedforward:
            return np.cumsum(np.concatenate(([u_leader], u_local)))
        return np.concatenate(([u_leader], u_local))
    return np.concatenate(([u_leader], follower_control(u_predecessor_delayed, u_local, terms)))


def autonomous_gains(gains, margin_m):
    """
    Gains of the communication-free fallback law.

    The potential constant moved so that V is minimal ``margin_m`` (m, >= 0) beyond the cooperative
    equilibrium gap; ``beta`` and ``sigma`` unchanged. The potential still grows without bound as
    the gap closes.
    """
    target_m = equilibrium_gap(gains.potential_c, gains.sigma) + margin_m
    return FollowerGains(gains.beta, gains.sigma,
                         float(potential_constant_for_gap(target_m, gains.sigma)))


def autonomous_control(gap_m, rel_speed_mps, v, own, predecessor, fallback_gains, terms):
    """
    Return the law a follower applies without its predecessor's control (m/s^2).

    The local law ``beta * z_v - grad V(z) (- f_k(v_k) + f_{k-1}(v_k))`` on the *instantaneous* gap
    and relative speed (no theta-shifted measurements: nothing communicated needs synchronising),
    without the feed-forward term, with the potential of :func:`autonomous_gains`. It needs only
    the follower's own sensors and the predecessor's model, which is known before the run.
    """
    return local_control(
        gap_m, rel_speed_mps, v, own, predecessor, fallback_gains,
        ControlTerms(feedforward=False,
                     heterogeneity_compensation=terms.heterogeneity_compensation,
                     delay_compensation=False, printed_potential_sign=False))

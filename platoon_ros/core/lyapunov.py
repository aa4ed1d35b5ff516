"""
Local Lyapunov function of a follower and its rate bound (Lemma 1, Theorem 1).

NOTES.md: with ``L_k = V + z_v^2/2`` (not the paper's ``(V + z_v^2)/2``) Lemma 1 holds exactly:
``dL_k/dt = z_v*(f_{k-1}(v_{k-1}) - f_{k-1}(v_k)) - beta_k*z_v^2 <= (alpha_{k-1} - beta_k)*z_v^2``.
"""
import numpy as np

from platoon_ros.core.potential import potential, sigma_norm
from platoon_ros.core.vehicle_model import resistance


def local_lyapunov(z, z_v, sigma, c):
    """``L_k = V(||z||_sigma) + z_v^2 / 2`` for gap z (m) and relative speed z_v (m/s)."""
    return potential(sigma_norm(z, sigma), c) + 0.5 * np.square(z_v)


def lyapunov_rate(v_predecessor, v, beta, predecessor):
    """Lemma 1 (corrected): ``dL_k/dt = z_v*(f_{k-1}(v_{k-1}) - f_{k-1}(v_k)) - beta*z_v^2``."""
    z_v = v_predecessor - v
    return z_v * (resistance(v_predecessor, predecessor) -
                  resistance(v, predecessor)) - beta * np.square(z_v)


def lyapunov_rate_bound(z_v, alpha_predecessor, beta):
    """Theorem 1's bound ``(alpha_{k-1} - beta_k) * z_v^2`` (<= 0 when beta_k > alpha_{k-1})."""
    return (alpha_predecessor - beta) * np.square(z_v)

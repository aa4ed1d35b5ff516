"""
The sigma-norm and the artificial potential function (APF) of the paper.

Lengths are in m. The sigma-norm treats a length as a plain number, so ``sigma`` (> 0) carries
the inverse unit of whatever it divides; with the paper's ``sigma = 1`` the sigma-norm of a gap in
m is a number of the same size as the gap.
"""
import numpy as np


def sigma_norm(z, sigma):
    """
    Sigma-norm of a scalar gap, eq. (nrm): ``||z||_sigma = (sqrt(1 + z^2) - 1) / sigma``.

    Parameters
    ----------
    z : float or ndarray
        Gap ``y_{k-1} - y_k`` (m).
    sigma : float
        Strictly positive constant of the norm.

    """
    return (np.sqrt(1.0 + np.square(z)) - 1.0) / sigma


def potential(s, c):
    """
    APF of Section VI, eq. (apfLucian): ``V(s) = ln(s^2) + c / s^2`` with ``s = ||z||_sigma``.

    ``c`` is the potential constant (100 in the paper); V has its unique minimum at ``s = sqrt(c)``
    and grows without bound as ``s -> 0`` (collision) and as ``s -> inf``.
    """
    s2 = np.square(s)
    return np.log(s2) + c / s2


def potential_derivative(s, c):
    """``dV/ds = 2/s - 2c/s^3`` for the APF of eq. (apfLucian)."""
    return 2.0 / s - 2.0 * c / (s * s * s)


def potential_gradient(z, sigma, c):
    """
    Gradient of V with respect to the follower's position y_k, the term of eq. (oursbis).

    With ``z = y_{k-1} - y_k`` and ``s = ||z||_sigma``:
    ``grad_{y_k} V = -V'(s) * z / (sigma * sqrt(1 + z^2))`` (1/m, i.e. m/s^2 per unit gain).
    The control law subtracts it: a gap above the minimum of V gives a negative gradient and the
    follower accelerates (NOTES.md, sign correction of eq. ours-del).
    """
    root = np.sqrt(1.0 + np.square(z))
    s = (root - 1.0) / sigma
    return -potential_derivative(s, c) * z / (sigma * root)


def equilibrium_gap(c, sigma):
    """
    Gap (m) at which V is minimal.

    ``||z||_sigma = sqrt(c)``, i.e. ``z = sqrt((1 + sigma*sqrt(c))^2 - 1)``; sqrt(120) = 10.954 m
    for c = 100, sigma = 1.
    """
    return np.sqrt(np.square(1.0 + sigma * np.sqrt(c)) - 1.0)


def potential_constant_for_gap(gap_m, sigma):
    """
    Inverse of :func:`equilibrium_gap`: the constant ``c`` whose potential is minimal at ``gap_m``.

    ``c = ||gap||_sigma^2``. Raises ``ValueError`` unless ``gap_m > 0``.
    """
    if not np.all(np.asarray(gap_m) > 0.0):
        raise ValueError(f'gap_m: expected a gap > 0 m, got {gap_m!r}')
    return np.square(sigma_norm(gap_m, sigma))

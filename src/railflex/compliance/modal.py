"""Free vibration of the elastic coordinates: M ddtheta + K dtheta = 0 (spec sections 3, 4).

Pure numerics on arrays; K is diagonal (kappa_e = k_e L_e^2 [N m/rad]) and M is (n_e, n_e)
[kg m^2]. Every function accepts a batch: leading dimensions broadcast.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ModalSolution:
    """Natural frequencies and mass-normalised modes.

    Attributes:
        omega_rad_s: Natural angular frequencies, ascending, shape (..., n).
        modes: Mode shapes as columns, Phi^T M Phi = I, shape (..., n, n).
    """

    omega_rad_s: np.ndarray
    modes: np.ndarray

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.omega_rad_s / (2 * np.pi)


def solve_modes(kappa: np.ndarray, mass: np.ndarray) -> ModalSolution:
    """Solve K phi = omega^2 M phi for K = diag(kappa) (batched).

    With S = K^(-1/2), the symmetric problem S M S psi = mu psi gives mu = 1/omega^2 and
    phi = S psi omega (mass-normalised). One ``numpy.linalg.eigh`` call on (..., n, n).

    Args:
        kappa: Torsional stiffnesses, shape (..., n) [N m/rad], > 0.
        mass: Mass matrices, shape (..., n, n) [kg m^2], symmetric positive definite.
    """
    s = 1.0 / np.sqrt(kappa)
    scaled = mass * s[..., :, None] * s[..., None, :]
    mu, psi = np.linalg.eigh(scaled)  # ascending mu = descending omega
    mu, psi = mu[..., ::-1], psi[..., ::-1]
    omega = 1.0 / np.sqrt(mu)
    modes = s[..., :, None] * psi * omega[..., None, :]
    return ModalSolution(omega, modes)


def modal_coordinates(
    solution: ModalSolution, mass: np.ndarray, dtheta0: np.ndarray, rate0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """a = Phi^T M dtheta0 [rad-ish] and b = Phi^T M dthetadot0 / omega, each shape (..., n)."""
    phi_t_m = np.swapaxes(solution.modes, -1, -2) @ mass
    a = phi_t_m @ dtheta0[..., None]
    b = phi_t_m @ rate0[..., None]
    return a[..., 0], b[..., 0] / solution.omega_rad_s


def free_response(
    solution: ModalSolution,
    mass: np.ndarray,
    dtheta0: np.ndarray,
    rate0: np.ndarray,
    times_s: np.ndarray,
) -> np.ndarray:
    """dtheta(t) = sum_n phi_n (a_n cos omega_n t + b_n sin omega_n t), shape (T, n) [rad].

    Single configuration only (mass (n, n)).
    """
    a, b = modal_coordinates(solution, mass, dtheta0, rate0)
    wt = np.outer(times_s, solution.omega_rad_s)
    coordinates = a * np.cos(wt) + b * np.sin(wt)
    return coordinates @ solution.modes.T


def response_bound(
    solution: ModalSolution, mass: np.ndarray, dtheta0: np.ndarray, rate0: np.ndarray
) -> np.ndarray:
    """Rigorous bound |dtheta_e(t)| <= sum_n |phi_en| sqrt(a_n^2 + b_n^2), shape (..., n) [rad].

    The corrected eq. 16; for a diagonal M it is sqrt(dtheta_e0^2 + (dthetadot_e0/omega_e)^2).
    """
    a, b = modal_coordinates(solution, mass, dtheta0, rate0)
    return bound_from_amplitudes(solution.modes, np.hypot(a, b))


def bound_from_amplitudes(modes: np.ndarray, amplitude: np.ndarray) -> np.ndarray:
    """sum_n |phi_en| A_n for modes (..., n, n) and modal amplitudes A = sqrt(a^2 + b^2)
    (..., n) [rad], shape (..., n)."""
    return (np.abs(modes) @ amplitude[..., None])[..., 0]


def tool_bound_from_amplitudes(
    jac_pos: np.ndarray, modes: np.ndarray, amplitude: np.ndarray
) -> np.ndarray:
    """Rigorous first-order bound of the tool error over the free response [m]:
    |e(t)| <= sum_n |J_pos phi_n| A_n, shape (...).

    Args:
        jac_pos: Linear rows of the elastic Jacobian, shape (..., 3, n) [m/rad].
        modes: Mass-normalised modes, shape (..., n, n) or (n, n).
        amplitude: Modal amplitudes A = sqrt(a^2 + b^2), shape (..., n) or (n,) [rad].
    """
    images = jac_pos @ modes  # J_pos phi_n (N, 3, n): 3-5x faster than einsum for contiguous
    return np.sum(np.sqrt(np.einsum("...ik,...ik->...k", images, images)) * amplitude, axis=-1)


def paper_frequencies(kappa: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """The paper's eq. 12: omega_e = sqrt(k_e L_e^2 / J_e), shape (..., n) [rad/s]."""
    return np.sqrt(kappa / inertia)


def paper_amplitudes(omega: np.ndarray, dtheta0: np.ndarray, rate0: np.ndarray) -> np.ndarray:
    """The paper's eq. 13: A_e^(n) = sqrt(dtheta_e0^2 + (dthetadot_e0/omega_n)^2).

    Returns shape (..., n_e, n_modes) [rad].
    """
    return np.sqrt(dtheta0[..., :, None] ** 2 + (rate0[..., :, None] / omega[..., None, :]) ** 2)


def paper_max_deviation(omega: np.ndarray, dtheta0: np.ndarray, rate0: np.ndarray) -> np.ndarray:
    """The paper's eq. 16 literally: dtheta_e_max = sum_n A_e^(n), shape (..., n_e) [rad]."""
    return paper_amplitudes(omega, dtheta0, rate0).sum(axis=-1)

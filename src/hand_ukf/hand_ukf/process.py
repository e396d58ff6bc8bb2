"""Constant-acceleration process model (thesis Eq. 4.4), linear, so the filter predicts it exactly with F and Q.

Per tracked component i: ``p += dt v + dt^2/2 a``, ``v += dt a``.  The process noise is diagonal and independent for
the position, velocity and acceleration parts (thesis Sec. 4.4.2, Table 4.1), given as variances per second and
scaled by ``dt`` so that the noise accumulated over a second does not depend on the frame rate.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

F64 = NDArray[np.float64]


def transition_matrix(k: int, dt: float) -> F64:
    """The (3k, 3k) matrix of Eq. 4.4 for k components."""
    eye = np.eye(k)
    F = np.eye(3 * k)
    F[:k, k:2 * k] = dt * eye
    F[:k, 2 * k:] = 0.5 * dt * dt * eye
    F[k:2 * k, 2 * k:] = dt * eye
    return F


def process_noise(q_pos: ArrayLike, q_vel: ArrayLike, q_acc: ArrayLike, dt: float) -> F64:
    """Diagonal Q = dt * diag(q_pos, q_vel, q_acc); each argument is (k,) variances per second."""
    return np.diag(dt * np.concatenate([np.asarray(q_pos, float), np.asarray(q_vel, float),
                                        np.asarray(q_acc, float)]))


def transition_fx(k: int) -> Callable[[F64, float], F64]:
    """Vectorized ``fx(sigmas (N, 3k), dt)`` of the same model, for sigma-point predictors (filterpy, tests)."""
    def fx(s: F64, dt: float) -> F64:
        return s @ transition_matrix(k, dt).T
    return fx

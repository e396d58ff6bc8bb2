"""Scaled sigma points (van der Merwe 2004; thesis Appendix D, Eq. D.1-D.4) with alpha, beta, kappa.

``lambda = alpha^2 (n + kappa) - n``; the 2n+1 points are ``x``, ``x + U_i`` and ``x - U_i`` where ``U_i`` is the i-th
row of the upper Cholesky factor of ``(n + lambda) P`` (the row convention of filterpy's MerweScaledSigmaPoints, so
the two agree point for point).  Weights: ``Wm_0 = lambda / (n + lambda)``, ``Wc_0 = Wm_0 + 1 - alpha^2 + beta``,
``Wm_i = Wc_i = 1 / (2 (n + lambda))``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .errors import ConfigError, NumericalError

F64 = NDArray[np.float64]


@dataclass
class MerweSigmaPoints:
    """Sigma-point generator for an ``n``-dimensional state."""

    n: int
    alpha: float = 1e-3
    beta: float = 2.0
    kappa: float = 0.0
    Wm: F64 = field(init=False, repr=False)
    Wc: F64 = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ConfigError("n", f"state dimension must be >= 1, got {self.n}")
        if not (0.0 < self.alpha <= 1.0):
            raise ConfigError("alpha", f"must be in (0, 1], got {self.alpha}")
        if self.n + self.kappa <= 0.0:
            raise ConfigError("kappa", f"n + kappa must be > 0 (n = {self.n}), got kappa = {self.kappa}")
        lam = self.lam
        c = 0.5 / (self.n + lam)
        self.Wm = np.full(2 * self.n + 1, c)
        self.Wc = np.full(2 * self.n + 1, c)
        self.Wm[0] = lam / (self.n + lam)
        self.Wc[0] = lam / (self.n + lam) + (1.0 - self.alpha ** 2 + self.beta)

    @property
    def lam(self) -> float:
        """The scaling parameter lambda (Eq. D.3)."""
        return self.alpha ** 2 * (self.n + self.kappa) - self.n

    @property
    def num_sigmas(self) -> int:
        """2n + 1."""
        return 2 * self.n + 1

    def sigma_points(self, x: F64, P: F64) -> F64:
        """(2n+1, n) sigma points of mean ``x`` and covariance ``P``; NumericalError if P is not PD."""
        try:
            u = np.linalg.cholesky((self.n + self.lam) * P).T
        except np.linalg.LinAlgError as exc:
            raise NumericalError(f"covariance is not positive definite (Cholesky failed, min diag "
                                 f"{float(np.min(np.diag(P))):.3g})") from exc
        out = np.empty((2 * self.n + 1, self.n))
        out[0] = x
        out[1:self.n + 1] = x + u
        out[self.n + 1:] = x - u
        return out

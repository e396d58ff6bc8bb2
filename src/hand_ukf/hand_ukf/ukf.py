"""Unscented Kalman Filter core (thesis Appendix D, Eq. D.1-D.14), vectorized over sigma points.

* The process and measurement functions are injected.  ``hx`` maps all sigma points at once, (N, n) -> (N, m); the
  generic sigma-point ``predict`` takes ``fx`` likewise, and ``predict_linear`` propagates exactly ``x = F x``,
  ``P = F P F^T + Q`` for a linear model (the constant-acceleration model is linear, so no sigma point is needed).
* ``residual_x`` / ``residual_z`` and ``x_mean_fn`` / ``z_mean_fn`` follow filterpy's signatures but are called once on
  whole arrays (they must broadcast), which lets angle components be wrapped and averaged on the circle.
* ``constrain`` is applied to every sigma point and to the estimate (the tracker clips joint limits and wraps angles
  there: the "clipped sigma points" constrained UKF of Kandepu, Foss & Imsland 2008); ``constrain_x``, when given,
  replaces it for the estimate alone (the tracker's also stops the rates that push a joint into its limit).
* Numerics: after every step P is symmetrized, gets ``jitter * I`` and is checked by a Cholesky factorization.  With
  ``repair`` a failed factorization floors the eigenvalues (of P, or of an indefinite innovation covariance S) and is
  counted in ``repairs``; without it, or when the repair fails too, or on a non-finite state, :class:`NumericalError`
  is raised, which the tracker answers by re-initializing and reporting a reset.
* With a diagonal R and more measurements than sigma points, the update uses the Woodbury identity on the D
  distinct measurement rows (see ``obs_dims``): with dZ = (Y_d - y)^T (m x D), C_d = diag of the weights Wc summed
  per row, X_d = the weighted state offsets summed per row (n x D), G = dZ^T R^-1 dZ and b = dZ^T R^-1 nu (D x D,
  D): S^-1 = R^-1 - R^-1 dZ (C_d^-1 + G)^-1 dZ^T R^-1, so K nu = X_d (I + G C_d)^-1 b,
  K S K^T = X_d G (I + C_d G)^-1 X_d^T and the NIS is nu^T R^-1 nu - b^T C_d (I + G C_d)^-1 b.  Only a D x D
  system is solved (not the m x m innovation covariance, nor one per sigma point), and the gain is applied without
  forming the n x m matrix K.
* ``obs_dims = k``: the measurement depends only on the first k state components (the tracker's positions; its
  velocities and accelerations enter h not at all).  With the upper Cholesky rows as sigma offsets, the rows k..n-1
  of the factor are zero in those components, so 2(n - k) sigma points equal the mean there and h is evaluated only
  on the 2k + 1 distinct ones; the others get the mean's value.  This is exact (the same x and P as evaluating all
  2n + 1), not an approximation: a third of the measurement cost at n = 3k.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import NumericalError, ObservationError
from .kernels import whitened_deviations
from .sigma import MerweSigmaPoints

F64 = NDArray[np.float64]
Residual = Callable[[F64, F64], F64]
MeanFn = Callable[[F64, F64], F64]


def _subtract(a: F64, b: F64) -> F64:
    return np.subtract(a, b)


def _mean(sigmas: F64, wm: F64) -> F64:
    return wm @ sigmas


@dataclass
class UpdateResult:
    """What one measurement update did: innovation size, its normalized squared Mahalanobis norm, the gain path."""

    nis: float
    m: int
    woodbury: bool
    z_pred: F64


class UKF:
    """A UKF over an ``n``-dimensional state with sigma points ``points``."""

    def __init__(self, points: MerweSigmaPoints, residual_x: Residual | None = None, x_mean_fn: MeanFn | None = None,
                 residual_z: Residual | None = None, z_mean_fn: MeanFn | None = None,
                 constrain: Callable[[F64], F64] | None = None, jitter: float = 0.0, repair: bool = False,
                 obs_dims: int | None = None, constrain_x: Callable[[F64], F64] | None = None) -> None:
        self.points = points
        self.n = points.n
        self.residual_x = residual_x or _subtract
        self.x_mean_fn = x_mean_fn or _mean
        self.residual_z = residual_z or _subtract
        self.z_mean_fn = z_mean_fn or _mean
        self.constrain = constrain
        self.constrain_x = constrain_x or constrain
        self.jitter = float(jitter)
        self.repair = bool(repair)
        self.repairs = 0
        if obs_dims is not None and not 0 < int(obs_dims) <= points.n:
            raise ObservationError(f"obs_dims must be in [1, {points.n}], got {obs_dims}")
        self.obs_dims = None if obs_dims is None else int(obs_dims)
        self.hx_evaluations = 0
        self.x = np.zeros(self.n)
        self.P = np.eye(self.n)

    # ------------------------------------------------------------------ state
    def reset(self, x: ArrayLike, P: ArrayLike) -> None:
        """Set the estimate (validated: finite, shapes, P symmetric PD)."""
        x = np.array(x, dtype=float).reshape(-1)
        P = np.array(P, dtype=float)
        if x.shape != (self.n,) or P.shape != (self.n, self.n):
            raise NumericalError(f"reset needs x ({self.n},) and P ({self.n}, {self.n}), got {x.shape}, {P.shape}")
        self.x = self._constrained_x(x)
        self.P = P
        self._check()

    def _constrained(self, s: F64) -> F64:
        return s if self.constrain is None else self.constrain(s)

    def _constrained_x(self, x: F64) -> F64:
        return x if self.constrain_x is None else self.constrain_x(x[None])[0]

    def _check(self) -> None:
        self.P = 0.5 * (self.P + self.P.T)
        if self.jitter:
            self.P[np.diag_indices(self.n)] += self.jitter
        if not (np.all(np.isfinite(self.x)) and np.all(np.isfinite(self.P))):
            raise NumericalError("state or covariance became non-finite")
        try:
            np.linalg.cholesky(self.P)
        except np.linalg.LinAlgError as exc:
            w, v = np.linalg.eigh(self.P)
            if not self.repair:
                raise NumericalError(f"covariance lost positive definiteness (Cholesky failed; min eigenvalue "
                                     f"{float(w[0]):.3g})") from exc
            floor = 1e-9 * max(float(w[-1]), 1e-12)
            self.P = (v * np.maximum(w, floor)) @ v.T
            self.P = 0.5 * (self.P + self.P.T)
            self.repairs += 1
            try:
                np.linalg.cholesky(self.P)
            except np.linalg.LinAlgError as exc2:
                raise NumericalError(f"covariance could not be repaired (eigenvalues {float(w[0]):.3g} .. "
                                     f"{float(w[-1]):.3g})") from exc2

    def sigma_points(self) -> F64:
        """(2n+1, n) sigma points of the current estimate, constrained."""
        return self._constrained(self.points.sigma_points(self.x, self.P))

    # ------------------------------------------------------------------ predict
    def predict_linear(self, F: F64, Q: F64) -> None:
        """Exact prediction through a linear model: x = F x, P = F P F^T + Q."""
        self.x = self._constrained_x(F @ self.x)
        self.P = F @ self.P @ F.T + Q
        self._check()

    def predict(self, fx: Callable[[F64, float], F64], dt: float, Q: F64) -> None:
        """Sigma-point prediction through a (vectorized) nonlinear ``fx(sigmas, dt)``.

        As in filterpy, the update then draws fresh sigma points from the predicted (x, P).
        """
        sig_f = fx(self.sigma_points(), dt)
        x = self.x_mean_fn(sig_f, self.points.Wm)
        d = self.residual_x(sig_f, x)
        self.x = x
        self.P = (d.T * self.points.Wc) @ d + Q
        self._check()

    # ------------------------------------------------------------------ update
    def _measure(self, sig: F64, hx: Callable[[F64], F64], m: int) -> tuple[F64, NDArray[np.intp]]:
        """Measurements of the distinct sigma points (D, m) and each sigma point's row among them (N,).

        Without ``obs_dims`` every point is distinct; with it, only the points that differ from the mean in the
        observed components are passed to ``hx`` and the rest map to the mean's row (exactly its value)."""
        if self.obs_dims is None:
            distinct = np.arange(sig.shape[0])
            rep = distinct
        else:
            k = self.obs_dims
            differ = np.any(sig[1:, :k] != sig[0, :k], axis=1)
            distinct = np.concatenate([[0], 1 + np.flatnonzero(differ)])
            rep = np.zeros(sig.shape[0], dtype=np.intp)
            rep[distinct] = np.arange(len(distinct))
        y = np.asarray(hx(sig[distinct]), dtype=float)
        if y.shape != (len(distinct), m):
            raise ObservationError(f"hx returned {y.shape}, expected ({len(distinct)}, {m})")
        self.hx_evaluations += len(distinct)
        return y, rep

    @staticmethod
    def _merge(rep: NDArray[np.intp], rows: int) -> F64:
        """(N, D) 0/1 matrix E with E[i, rep[i]] = 1: sums the sigma points that share a measurement row."""
        e = np.zeros((len(rep), rows))
        e[np.arange(len(rep)), rep] = 1.0
        return e

    def update(self, z: ArrayLike, R: ArrayLike, hx: Callable[[F64], F64], woodbury: bool | None = None
               ) -> UpdateResult:
        """Measurement update with ``z`` (m,), noise ``R`` ((m,) diagonal variances or (m, m)) and ``hx``.

        Sums over sigma points that share a measurement row (see ``obs_dims``) are taken once per distinct row with
        the summed weights, so the m-sized products cost D, not N, rows."""
        z = np.asarray(z, dtype=float).reshape(-1)
        R = np.asarray(R, dtype=float)
        m = z.size
        if R.shape not in ((m,), (m, m)):
            raise ObservationError(f"R must be ({m},) or ({m}, {m}) for {m} measurements, got {R.shape}")
        sig = self.sigma_points()
        y, rep = self._measure(sig, hx, m)
        n_sig, rows = sig.shape[0], len(y)
        wm, wc = self.points.Wm, self.points.Wc
        wm_d = np.bincount(rep, wm, minlength=rows).astype(np.float64, copy=False)
        wc_d = np.bincount(rep, wc, minlength=rows).astype(np.float64, copy=False)
        dx = self.residual_x(sig, self.x)                  # (N, n)
        Xd = (dx.T * wc) @ self._merge(rep, rows)          # (n, D): weighted state offsets summed per row
        diag = R.ndim == 1
        use_w = (diag and m > n_sig) if woodbury is None else (woodbury and diag)
        dx_gain = None
        if use_w:
            sr = np.sqrt(1.0 / R)                          # R^-1/2
            if self.z_mean_fn is _mean and self.residual_z is _subtract:
                zp, dh = whitened_deviations(y, wm_d, sr)  # one compiled pass instead of three over (D, m)
            else:
                zp = self.z_mean_fn(y, wm_d)
                dh = self.residual_z(y, zp) * sr
            nu_h = sr * self.residual_z(z, zp)
            G = dh @ dh.T                                  # dZ^T R^-1 dZ (D, D), a symmetric rank-m product
            b = dh @ nu_h                                  # dZ^T R^-1 nu (D,)
            A = np.eye(rows) + G * wc_d                    # I + G C_d (C_d = diag of the summed weights)
            try:
                sol = np.linalg.solve(A, np.concatenate([G, b[:, None]], axis=1))
            except np.linalg.LinAlgError:
                sol = None
            if sol is not None and np.all(np.isfinite(sol)):
                H = 0.5 * (sol[:, :-1] + sol[:, :-1].T)    # G (I + C_d G)^-1, symmetric
                g = sol[:, -1]                             # (I + G C_d)^-1 b
                dx_gain = Xd @ g                           # K nu without forming the n x m gain
                P_new = self.P - Xd @ H @ Xd.T
                nis = float(nu_h @ nu_h - (wc_d * b) @ g)
            else:
                use_w = False                              # singular D x D system: take the dense path
        else:
            zp = self.z_mean_fn(y, wm_d)
        if dx_gain is None:
            dz = self.residual_z(y, zp)                    # (D, m): one row per distinct measurement
            nu = self.residual_z(z, zp)
            S = (dz.T * wc_d) @ dz + (np.diag(R) if diag else R)
            Pxz = Xd @ dz
            try:
                cf = np.linalg.cholesky(S)
            except np.linalg.LinAlgError as exc:
                if not self.repair:
                    raise NumericalError("innovation covariance is not positive definite") from exc
                w, v = np.linalg.eigh(S)
                S = (v * np.maximum(w, float(np.min(R if diag else np.diag(R))))) @ v.T
                S = 0.5 * (S + S.T)
                self.repairs += 1
                cf = np.linalg.cholesky(S)
            K = np.linalg.solve(cf.T, np.linalg.solve(cf, Pxz.T)).T
            P_new = self.P - K @ S @ K.T
            w = np.linalg.solve(cf, nu)
            nis = float(w @ w)
            dx_gain = K @ nu
        self.P = P_new
        self.x = self._constrained_x(self.x + dx_gain)
        self._check()
        return UpdateResult(nis=nis, m=m, woodbury=use_w, z_pred=zp)

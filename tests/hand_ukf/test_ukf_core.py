"""UKF core: agreement with filterpy (x and P to 1e-9), positive definiteness over 10,000 hard steps, wrapping."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from hand_ukf.errors import ConfigError, NumericalError, ObservationError
from hand_ukf.process import process_noise, transition_fx, transition_matrix
from hand_ukf.sigma import MerweSigmaPoints
from hand_ukf.state import StateLayout
from hand_ukf.ukf import UKF

K = 3  # x, y, heading (wrapped), each with velocity and acceleration
N = 3 * K
LAYOUT = StateLayout(("wrist_x", "wrist_y", "wrist_yaw"), ())
BEACONS = np.array([[0.0, 0.0], [4.0, 0.5], [1.0, 5.0], [-3.0, 2.0]])


def hx_batch(s: np.ndarray) -> np.ndarray:
    """Range and bearing (relative to heading) to four beacons: (N, 9) -> (N, 8), nonlinear."""
    s = np.atleast_2d(s)
    d = BEACONS[None] - s[:, None, :2]
    rng = np.hypot(d[..., 0], d[..., 1])
    brg = np.arctan2(d[..., 1], d[..., 0]) - s[:, None, 2]
    return np.concatenate([rng, brg], axis=1)


def residual_z(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = np.subtract(a, b)
    d[..., 4:] = (d[..., 4:] + np.pi) % (2 * np.pi) - np.pi
    return d


def z_mean(sig: np.ndarray, wm: np.ndarray) -> np.ndarray:
    z = wm @ sig
    z[4:] = np.arctan2(wm @ np.sin(sig[:, 4:]), wm @ np.cos(sig[:, 4:]))
    return z


def make_pair(alpha: float, beta: float, kappa: float):
    ours = UKF(MerweSigmaPoints(N, alpha, beta, kappa), residual_x=LAYOUT.residual, x_mean_fn=LAYOUT.mean,
               residual_z=residual_z, z_mean_fn=z_mean, constrain=LAYOUT.constrain)
    fx = transition_fx(K)
    ref = UnscentedKalmanFilter(dim_x=N, dim_z=8, dt=0.05, hx=lambda x: hx_batch(x)[0], fx=lambda x, dt: fx(x, dt),
                                points=MerweScaledSigmaPoints(N, alpha, beta, kappa, subtract=LAYOUT.residual),
                                residual_x=LAYOUT.residual, x_mean_fn=LAYOUT.mean, residual_z=residual_z,
                                z_mean_fn=z_mean)
    return ours, ref


@pytest.mark.parametrize("alpha,beta,kappa", [(0.5, 2.0, 0.0), (0.1, 2.0, 0.0), (1.0, 2.0, 3.0 - N)])
def test_ukf_matches_filterpy(alpha: float, beta: float, kappa: float) -> None:
    rng = np.random.default_rng(1)
    ours, ref = make_pair(alpha, beta, kappa)
    x0 = np.array([1.0, 1.5, 3.0, 0.3, -0.2, 0.4, 0.0, 0.0, 0.1])
    P0 = np.diag([0.2, 0.2, 0.3, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05])
    ours.reset(x0, P0)
    ref.x, ref.P = x0.copy(), P0.copy()
    dt = 0.05
    Q = process_noise([1e-3] * K, [1e-2] * K, [1e-1] * K, dt)
    R = np.array([0.05] * 4 + [0.01] * 4)
    truth = x0.copy()
    F = transition_matrix(K, dt)
    ref.Q = Q
    for step in range(30):
        truth = F @ truth
        z = residual_z(hx_batch(truth)[0] + rng.normal(0, 0.05, 8), np.zeros(8))
        # predict: ours linear-exact, filterpy through sigma points of the same linear model
        ours.predict_linear(F, Q)
        ref.predict(dt=dt)
        np.testing.assert_allclose(ours.x, LAYOUT.constrain(ref.x[None])[0], atol=1e-9, rtol=0)
        np.testing.assert_allclose(ours.P, ref.P, atol=1e-9, rtol=0)
        # update: both from fresh sigma points of the same prior
        woodbury = step % 2 == 0
        ours.update(z, R, hx_batch, woodbury=woodbury)
        ref.update(z, R=np.diag(R))
        np.testing.assert_allclose(ours.x, LAYOUT.constrain(ref.x[None])[0], atol=1e-9, rtol=0)
        np.testing.assert_allclose(ours.P, ref.P, atol=1e-9, rtol=0)
        ref.x = LAYOUT.constrain(ref.x[None])[0]


def test_ukf_obs_dims_is_exact_and_evaluates_fewer_points() -> None:
    """h depends on the positions only: with ``obs_dims = K`` the filter evaluates h on 2K + 1 sigma points instead
    of 2N + 1 and still gives filterpy's x and P to 1e-9."""
    rng = np.random.default_rng(3)
    _, ref = make_pair(0.1, 2.0, 0.0)
    fast = UKF(MerweSigmaPoints(N, 0.1, 2.0, 0.0), residual_x=LAYOUT.residual, x_mean_fn=LAYOUT.mean,
               residual_z=residual_z, z_mean_fn=z_mean, constrain=LAYOUT.constrain, obs_dims=K)
    x0 = np.array([1.0, 1.5, 3.0, 0.3, -0.2, 0.4, 0.0, 0.0, 0.1])
    P0 = np.diag([0.2, 0.2, 0.3, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05]) + 0.01
    fast.reset(x0, P0)
    ref.x, ref.P = x0.copy(), P0.copy()
    dt = 0.05
    Q = process_noise([1e-3] * K, [1e-2] * K, [1e-1] * K, dt)
    ref.Q = Q
    F = transition_matrix(K, dt)
    for step in range(10):
        z = residual_z(hx_batch(x0)[0] + rng.normal(0, 0.05, 8), np.zeros(8))
        fast.predict_linear(F, Q)
        ref.predict(dt=dt)
        fast.update(z, np.array([0.05] * 4 + [0.01] * 4), hx_batch, woodbury=step % 2 == 0)
        ref.update(z, R=np.diag([0.05] * 4 + [0.01] * 4))
        np.testing.assert_allclose(fast.x, LAYOUT.constrain(ref.x[None])[0], atol=1e-9, rtol=0)
        np.testing.assert_allclose(fast.P, ref.P, atol=1e-9, rtol=0)
        ref.x = LAYOUT.constrain(ref.x[None])[0]
    assert fast.hx_evaluations == 10 * (2 * K + 1)
    with pytest.raises(ObservationError, match="obs_dims"):
        UKF(MerweSigmaPoints(N), obs_dims=N + 1)


def test_ukf_woodbury_with_default_measurement_functions_matches_filterpy() -> None:
    """More measurements than sigma points, plain (unwrapped) measurements and ``obs_dims``: the Woodbury update
    on the distinct rows (the tracker's path) gives filterpy's x and P to 1e-9 and the dense update's NIS."""
    rng = np.random.default_rng(7)
    lay = StateLayout(("wrist_x", "wrist_y", "wrist_z"), ())
    A = rng.normal(size=(40, K))

    def hx(s: np.ndarray) -> np.ndarray:
        return np.tanh(np.atleast_2d(s)[:, :K] @ A.T)

    R = rng.uniform(0.01, 0.05, 40)
    fast = UKF(MerweSigmaPoints(N, 0.1, 2.0, 0.0), residual_x=lay.residual, x_mean_fn=lay.mean, obs_dims=K)
    dense = UKF(MerweSigmaPoints(N, 0.1, 2.0, 0.0), residual_x=lay.residual, x_mean_fn=lay.mean, obs_dims=K)
    ref = UnscentedKalmanFilter(dim_x=N, dim_z=40, dt=0.05, hx=lambda x: hx(x)[0], fx=lambda x, dt: x,
                                points=MerweScaledSigmaPoints(N, 0.1, 2.0, 0.0, subtract=lay.residual),
                                residual_x=lay.residual, x_mean_fn=lay.mean)
    x0 = np.array([0.2, -0.1, 0.3, 0.1, 0.0, -0.1, 0.0, 0.05, 0.0])
    P0 = np.diag([0.2, 0.1, 0.3, 0.1, 0.1, 0.1, 0.05, 0.05, 0.05]) + 0.01
    for f in (fast, dense):
        f.reset(x0, P0)
    ref.x, ref.P, ref.Q = x0.copy(), P0.copy(), np.zeros((N, N))
    for _ in range(5):
        z = hx(x0 + rng.normal(0, 0.1, N))[0] + rng.normal(0, 0.1, 40)
        res = fast.update(z, R, hx)
        res_dense = dense.update(z, R, hx, woodbury=False)
        ref.predict()                                    # identity model, no noise: filterpy's sigma points
        ref.update(z, R=np.diag(R))
        assert res.woodbury and not res_dense.woodbury
        np.testing.assert_allclose(fast.x, ref.x, atol=1e-9, rtol=0)
        np.testing.assert_allclose(fast.P, ref.P, atol=1e-9, rtol=0)
        np.testing.assert_allclose(dense.x, ref.x, atol=1e-9, rtol=0)
        assert res.nis == pytest.approx(res_dense.nis, rel=1e-9)
        dense.x, dense.P = fast.x.copy(), fast.P.copy()


def test_ukf_generic_predict_matches_filterpy() -> None:
    ours, ref = make_pair(0.3, 2.0, 0.0)
    x0 = np.array([0.5, -1.0, 3.1, 0.2, 0.1, 0.5, 0.0, 0.0, 0.0])
    ours.reset(x0, np.eye(N) * 0.1)
    ref.x, ref.P = x0.copy(), np.eye(N) * 0.1
    Q = process_noise([1e-3] * K, [1e-2] * K, [1e-1] * K, 0.1)
    ref.Q = Q
    ours.predict(transition_fx(K), 0.1, Q)
    ref.predict(dt=0.1)
    np.testing.assert_allclose(ours.x, LAYOUT.constrain(ref.x[None])[0], atol=1e-9, rtol=0)
    np.testing.assert_allclose(ours.P, ref.P, atol=1e-9, rtol=0)
    z = hx_batch(x0)[0]
    ours.update(z, np.full(8, 0.02), hx_batch)
    ref.update(z, R=np.eye(8) * 0.02)
    np.testing.assert_allclose(ours.x, LAYOUT.constrain(ref.x[None])[0], atol=1e-9, rtol=0)
    np.testing.assert_allclose(ours.P, ref.P, atol=1e-9, rtol=0)


@pytest.mark.slow
def test_ukf_covariance_stays_pd_over_10000_hard_steps() -> None:
    """Near-singular process noise, very precise nonlinear measurements, dt spanning 3 decades, a heading that winds
    through +-pi many times: P must stay symmetric PD at every step, with (almost) no eigenvalue repair."""
    rng = np.random.default_rng(7)
    ukf = UKF(MerweSigmaPoints(N, 0.1, 2.0, 0.0), residual_x=LAYOUT.residual, x_mean_fn=LAYOUT.mean,
              residual_z=residual_z, z_mean_fn=z_mean, constrain=LAYOUT.constrain, jitter=1e-12, repair=True)
    truth = np.array([1.0, 1.0, 0.0, 0.5, 0.0, 3.0, 0.0, 0.0, 0.0])
    ukf.reset(truth + rng.normal(0, 0.05, N), np.eye(N) * 0.1)
    sd = np.r_[np.full(4, 1e-3), np.full(4, 1e-4)]
    q = ([1e-12] * K, [1e-10] * K, [0.5] * K)
    errs = []
    for step in range(10_000):
        dt = float(rng.choice([1e-4, 0.01, 0.1]))
        F = transition_matrix(K, dt)
        Q = process_noise(*q, dt)
        truth = LAYOUT.constrain((F @ truth + rng.normal(0, 1, N) * np.sqrt(np.diag(Q)))[None])[0]
        truth[6:] = np.clip(truth[6:], -2, 2)
        truth[3:5] = np.clip(truth[3:5], -1, 1)
        ukf.predict_linear(F, Q)
        z = residual_z(hx_batch(truth)[0] + rng.normal(0, 1, 8) * sd, np.zeros(8))
        ukf.update(z, sd ** 2, hx_batch, woodbury=bool(step % 2))
        errs.append(abs(ukf.x[0] - truth[0]))
        if step % 250 == 0:
            assert np.allclose(ukf.P, ukf.P.T, atol=0, rtol=0)
            assert np.linalg.eigvalsh(ukf.P)[0] > 0
        assert -np.pi <= ukf.x[2] < np.pi
    np.linalg.cholesky(ukf.P)
    assert ukf.repairs <= 10, ukf.repairs
    assert np.median(errs[100:]) < 1e-2


def test_ukf_angle_wrapping_at_pi() -> None:
    """Sigma points straddling +-pi average to ~pi, not 0, and the estimate stays wrapped."""
    pts = MerweSigmaPoints(N, 0.5, 2.0, 0.0)
    x = np.zeros(N)
    x[2] = np.pi - 0.01
    sig = LAYOUT.constrain(pts.sigma_points(x, np.eye(N) * 0.01))
    assert np.any(sig[:, 2] < 0) and np.any(sig[:, 2] > 3.0)
    m = LAYOUT.mean(sig, pts.Wm)
    assert abs(LAYOUT.residual(m, x)[2]) < 1e-9
    d = LAYOUT.residual(np.array([[0, 0, -np.pi + 0.02] + [0] * 6]), x)
    assert abs(d[0, 2] - 0.03) < 1e-12
    ukf = UKF(pts, residual_x=LAYOUT.residual, x_mean_fn=LAYOUT.mean, constrain=LAYOUT.constrain)
    x[5] = 4.0  # yaw rate pushes the heading across +pi
    ukf.reset(x, np.eye(N) * 1e-3)
    ukf.predict_linear(transition_matrix(K, 0.01), np.eye(N) * 1e-6)
    assert -np.pi <= ukf.x[2] < -np.pi + 0.04


def test_ukf_bad_parameters_and_non_pd_are_refused() -> None:
    with pytest.raises(ConfigError, match="alpha"):
        MerweSigmaPoints(N, 0.0)
    with pytest.raises(ConfigError, match="kappa"):
        MerweSigmaPoints(N, 0.5, 2.0, -N)
    ukf = UKF(MerweSigmaPoints(N))
    with pytest.raises(NumericalError, match="positive definite"):
        ukf.reset(np.zeros(N), -np.eye(N))
    with pytest.raises(NumericalError, match="non-finite"):
        ukf.reset(np.full(N, np.nan), np.eye(N))

import numpy as np
import pytest
from filterpy.common import Q_continuous_white_noise
from filterpy.kalman import IMMEstimator, KalmanFilter

from drow_track.config import MotionConfig
from drow_track.motion import H, MotionModel, combine, cv_matrices


def test_cv_q_equals_filterpy():
    for dt in (0.01, 0.077, 0.5):
        F, Q = cv_matrices(dt, 1.7)
        ref = Q_continuous_white_noise(2, dt, 1.7, block_size=2, order_by_dim=False)
        np.testing.assert_allclose(Q, ref, atol=1e-14)
        assert F[0, 2] == F[1, 3] == dt


def _kf(model, F, Q, x0, P0):
    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.F, kf.Q, kf.H, kf.R = F.copy(), Q.copy(), H.copy(), model.R.copy()
    kf.x, kf.P = x0.copy(), P0.copy()
    return kf


def test_batch_cv_equals_filterpy_kalmanfilter():
    rng = np.random.default_rng(0)
    model = MotionModel(MotionConfig(model="cv"))
    n, dt = 5, 0.08
    x, P, mu = model.birth(rng.uniform(-5, 5, (n, 2)))
    x[:, 0, 2:] = rng.normal(0, 1, (n, 2))
    F, Q = model.matrices(dt)
    kfs = [_kf(model, F[0], Q[0], x[i, 0], P[i, 0]) for i in range(n)]
    for _ in range(6):
        x, P, mu = model.predict(x, P, mu, dt)
        z = x[:, 0, :2] + rng.normal(0, 0.1, (n, 2))
        x, P, mu, loglik = model.update(x, P, mu, z)
        for i, kf in enumerate(kfs):
            kf.predict()
            kf.update(z[i])
            np.testing.assert_allclose(x[i, 0], kf.x, atol=1e-10)
            np.testing.assert_allclose(P[i, 0], kf.P, atol=1e-10)
            assert loglik[i] == pytest.approx(kf.log_likelihood, abs=1e-9)


def test_batch_imm_equals_filterpy_imm():
    rng = np.random.default_rng(1)
    model = MotionModel(MotionConfig(model="imm"))
    n, dt = 4, 0.1
    truth = rng.uniform(-5, 5, (n, 2))
    x, P, mu = model.birth(truth)
    F, Q = model.matrices(dt)
    Pi = model.transition(dt)
    imms = []
    for i in range(n):
        filters = [_kf(model, F[j], Q[j], x[i, j], P[i, j]) for j in range(2)]
        imms.append(IMMEstimator(filters, mu[i].copy(), Pi.copy()))
    for k in range(8):
        x, P, mu = model.predict(x, P, mu, dt)
        truth = truth + (0.1 if k < 4 else 0.0)
        z = truth + rng.normal(0, 0.1, (n, 2))
        x, P, mu, _ = model.update(x, P, mu, z)
        xc, Pc = combine(x, P, mu)
        for i, imm in enumerate(imms):
            imm.predict()
            imm.update(z[i])
            np.testing.assert_allclose(mu[i], imm.mu, atol=1e-9)
            np.testing.assert_allclose(xc[i], imm.x, atol=1e-9)
            np.testing.assert_allclose(Pc[i], imm.P, atol=1e-9)
            for j, f in enumerate(imm.filters):
                np.testing.assert_allclose(x[i, j], f.x, atol=1e-9)


def test_transition_rows_sum_to_one_and_scale_with_dt():
    model = MotionModel(MotionConfig())
    a, b = model.transition(0.05), model.transition(0.5)
    np.testing.assert_allclose(a.sum(1), 1.0)
    assert b[0, 1] > a[0, 1]

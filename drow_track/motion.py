"""Motion models and batched Kalman / IMM equations over stacked track hypotheses.

State x = [x, y, vx, vy]; measurement z = H x + v with H = [I 0], R = sigma_r^2 I.
Every filter state is held per model: x (h, M, 4), P (h, M, 4, 4), mode probabilities mu (h, M);
the constant-velocity tracker is the M = 1 case, the IMM has M = 2 (CV, near-stationary).
The batched equations are the textbook ones filterpy implements per object; the tests check
them against `filterpy.kalman.KalmanFilter` and `IMMEstimator` to float tolerance, which is why
filterpy stays the reference implementation while this module runs the hot path.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .config import MotionConfig

H = np.hstack([np.eye(2), np.zeros((2, 2))])
LOG_2PI = float(np.log(2.0 * np.pi))


def cv_matrices(dt: float, q: float) -> tuple[np.ndarray, np.ndarray]:
    """Constant velocity: F = [[I, dt I], [0, I]], Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]]."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    Q = np.zeros((4, 4))
    Q[0, 0] = Q[1, 1] = q * dt**3 / 3.0
    Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt**2 / 2.0
    Q[2, 2] = Q[3, 3] = q * dt
    return F, Q


def stationary_matrices(dt: float, q_s: float, sigma_v: float) -> tuple[np.ndarray, np.ndarray]:
    """Near-stationary: position random walk, velocity reset, F = diag(1, 1, 0, 0), Q = diag(q_s dt, q_s dt, sv^2, sv^2)."""
    F = np.diag([1.0, 1.0, 0.0, 0.0])
    Q = np.diag([q_s * dt, q_s * dt, sigma_v**2, sigma_v**2])
    return F, Q


def inv2(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse and determinant of stacked 2x2 matrices S (..., 2, 2)."""
    a, b, c, d = S[..., 0, 0], S[..., 0, 1], S[..., 1, 0], S[..., 1, 1]
    det = a * d - b * c
    inv = np.empty_like(S)
    inv[..., 0, 0] = d / det
    inv[..., 0, 1] = -b / det
    inv[..., 1, 0] = -c / det
    inv[..., 1, 1] = a / det
    return inv, det


def combine(x: np.ndarray, P: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moment-matched mixture: x = sum_j w_j x_j, P = sum_j w_j (P_j + (x_j - x)(x_j - x)')."""
    if x.shape[1] == 1:
        return x[:, 0], P[:, 0]
    xc = np.einsum("hj,hjd->hd", w, x)
    y = x - xc[:, None, :]
    Pc = np.einsum("hj,hjde->hde", w, P + y[..., :, None] * y[..., None, :])
    return xc, Pc


@dataclass(frozen=True)
class MotionModel:
    """The configured model set: per-model F(dt), Q(dt), the Markov switching matrix Pi(dt), R."""

    config: MotionConfig

    @property
    def n_models(self) -> int:
        """M: 1 for CV, 2 for the IMM."""
        return 1 if self.config.model == "cv" else 2

    @cached_property
    def R(self) -> np.ndarray:
        """Measurement noise R = sigma_r^2 I (made once; read-only)."""
        R = np.eye(2) * self.config.measurement_std**2
        R.flags.writeable = False
        return R

    def matrices(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Stacked F (M, 4, 4) and Q (M, 4, 4) for a time step dt."""
        c = self.config
        F, Q = cv_matrices(dt, c.accel_noise)
        if self.n_models == 1:
            return F[None], Q[None]
        Fs, Qs = stationary_matrices(dt, c.stationary_position_noise, c.stationary_velocity_std)
        return np.stack([F, Fs]), np.stack([Q, Qs])

    def transition(self, dt: float) -> np.ndarray:
        """Pi[i, j] = p(model j at k | model i at k-1); leaving model i has prob 1 - exp(-dt/tau_i)."""
        c = self.config
        if self.n_models == 1:
            return np.ones((1, 1))
        p_cv = 1.0 - np.exp(-dt / c.sojourn_cv_s)
        p_st = 1.0 - np.exp(-dt / c.sojourn_stationary_s)
        return np.array([[1.0 - p_cv, p_cv], [p_st, 1.0 - p_st]])

    def birth(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """New hypotheses at positions z (n, 2): x = [z, 0, 0], P = diag(sigma_r^2, sigma_r^2, sv0^2, sv0^2)."""
        c = self.config
        n, M = len(z), self.n_models
        x = np.zeros((n, M, 4))
        x[:, :, :2] = z[:, None, :]
        P0 = np.diag([c.measurement_std**2] * 2 + [c.init_velocity_std**2] * 2)
        P = np.broadcast_to(P0, (n, M, 4, 4)).copy()
        if M == 1:
            mu = np.ones((n, 1))
        else:
            mu = np.tile([1.0 - c.init_stationary_prob, c.init_stationary_prob], (n, 1))
        return x, P, mu

    def predict(
        self, x: np.ndarray, P: np.ndarray, mu: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """IMM mixing then per-model prediction x_j = F_j x0_j, P_j = F_j P0_j F_j' + Q_j.

        Mixing: cbar_j = sum_i Pi_ij mu_i, omega_ij = Pi_ij mu_i / cbar_j,
        x0_j = sum_i omega_ij x_i, P0_j = sum_i omega_ij (P_i + (x_i - x0_j)(x_i - x0_j)').
        Returns the predicted x, P and the predicted mode probabilities cbar.
        """
        dt = float(min(max(dt, 0.0), self.config.max_dt))
        F, Q = self.matrices(dt)
        if self.n_models > 1 and len(x):
            Pi = self.transition(dt)
            cbar = mu @ Pi
            omega = Pi[None] * mu[:, :, None] / cbar[:, None, :]
            x0 = np.einsum("hij,hid->hjd", omega, x)
            y = x[:, :, None, :] - x0[:, None, :, :]  # (h, i, j, d)
            P0 = np.einsum("hij,hijde->hjde", omega, P[:, :, None] + y[..., :, None] * y[..., None, :])
        else:
            cbar, x0, P0 = mu, x, P
        xp = np.einsum("jde,hje->hjd", F, x0)
        Pp = F @ P0 @ np.swapaxes(F, -1, -2) + Q
        return xp, Pp, cbar

    def innovation(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """S = H P H' + R with its inverse and log|2 pi S| (for any stacked P (..., 4, 4))."""
        S = P[..., :2, :2] + self.R
        Sinv, det = inv2(S)
        return S, Sinv, 2.0 * LOG_2PI + np.log(det)

    def update(
        self, x: np.ndarray, P: np.ndarray, cbar: np.ndarray, z: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Kalman update of hypotheses x (p, M, 4), P (p, M, 4, 4) with measurements z (p, 2).

        y = z - H x, S = H P H' + R, K = P H' S^-1, x+ = x + K y,
        P+ = (I - K H) P (I - K H)' + K R K' (Joseph form, as filterpy);
        mu+_j ∝ cbar_j N(y_j; 0, S_j). Also returns ln sum_j cbar_j N(y_j; 0, S_j), the
        measurement log-likelihood used by the track score.
        """
        R = self.R
        y = z[:, None, :] - x[..., :2]
        S, Sinv, logdet = self.innovation(P)
        K = P[..., :, :2] @ Sinv  # (p, M, 4, 2)
        xn = x + np.einsum("pmij,pmj->pmi", K, y)
        IKH = np.broadcast_to(np.eye(4), K.shape[:-2] + (4, 4)).copy()
        IKH[..., :, :2] -= K
        Pn = IKH @ P @ np.swapaxes(IKH, -1, -2) + K @ R @ np.swapaxes(K, -1, -2)
        d2 = np.einsum("pmi,pmij,pmj->pm", y, Sinv, y)
        loglik_j = -0.5 * (d2 + logdet)
        with np.errstate(divide="ignore"):
            a = np.log(cbar) + loglik_j
        amax = a.max(axis=1, keepdims=True)
        w = np.exp(a - amax)
        tot = w.sum(axis=1, keepdims=True)
        mu = w / tot
        loglik = (amax + np.log(tot))[:, 0]
        return xn, Pn, mu, loglik

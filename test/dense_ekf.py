"""A slow, obviously correct BIP EKF: full matrices, the paper's equations taken literally.

State in model order ``[phase, phase velocity, w_1 ... w_D]``; H (Eq. 5) is the full
D_o x n Jacobian with zero columns for the controlled DoFs; covariance update in Joseph form.
Used only by tests, as the reference the fast filter must match.
"""
import numpy as np

from bip_ros.core.filter import process_noise


class DenseEkf:
    def __init__(self, model, config):
        self.m = model
        self.cfg = config
        n = 2 + model.n_weights
        self.mu = np.zeros(n)
        self.mu[0] = config.initial_phase
        self.mu[1] = model.phase_velocity_mean
        self.mu[2:] = model.mean_w
        self.P = np.zeros((n, n))
        self.P[0, 0] = model.phase_var
        self.P[1, 1] = model.phase_velocity_var
        self.P[2:, 2:] = model.cov_w
        self.R = np.diag(model.noise_var[model.observed_idx] * config.measurement_noise_scale)

    def predict(self, dt):
        n = self.mu.size
        G = np.eye(n)
        G[0, 1] = dt
        Q = np.zeros((n, n))
        q = self.cfg.phase_accel_noise       # None / negative: the model's (1e-3 if untuned)
        if q is None or q < 0:
            q = 1e-3 if self.m.phase_accel_noise is None else self.m.phase_accel_noise
        Q[:2, :2] = process_noise(dt, q)
        self.mu = G @ self.mu
        self.P = G @ self.P @ G.T + Q
        self.clip()

    def update(self, y):
        m = self.m
        n = self.mu.size
        z = (np.asarray(y) - m.offset[m.observed_idx]) / m.scale[m.observed_idx]
        slices = m.weight_slices()
        H = np.zeros((len(m.observed_idx), n))
        h = np.zeros(len(m.observed_idx))
        phase = self.mu[0]
        for k, d in enumerate(m.observed_idx):
            sl = slices[d]
            phi = m.bases[d].values(phase)[0]
            dphi = m.bases[d].derivatives(phase)[0]
            w = self.mu[2 + sl.start:2 + sl.stop]
            h[k] = phi @ w
            H[k, 0] = dphi @ w
            H[k, 2 + sl.start:2 + sl.stop] = phi
        S = H @ self.P @ H.T + self.R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.mu = self.mu + K @ (z - h)
        A = np.eye(n) - K @ H
        self.P = A @ self.P @ A.T + K @ self.R @ K.T
        self.clip()

    def clip(self):
        self.mu[0] = min(max(self.mu[0], 0.0), 1.0)
        self.mu[1] = max(self.mu[1], self.cfg.min_phase_velocity)

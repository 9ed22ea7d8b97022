"""A slow, obviously correct BIP EKF: full matrices, the paper's equations taken literally.

State in model order ``[phase, phase velocity, w_1 ... w_D]``; H (Eq. 5) is the full
D_o x n Jacobian with zero columns for the controlled DoFs; covariance update in Joseph form.
Used only by tests, as the reference the fast filter must match.

Independent of the code under test: nothing is imported from ``bip_ros``. The model and the
filter config are read as plain data (arrays, basis sizes and widths, config fields); the
basis functions, their phase derivatives, the weight layout and the process noise are all
computed here from their definitions:

* Gaussian basis (Sec. III-A): ``B`` bumps ``exp(-(phase - c_b)^2 / (2 sigma^2))`` with centres
  evenly spread over [0, 1] (one centre at 0.5 when ``B == 1``) and ``sigma`` the basis width,
  by default the centre spacing ``1 / (B - 1)``;
* process noise ``Q_t`` (Eq. 4, "discrete white noise"): the covariance that a white phase
  acceleration of spectral density ``q`` adds to (phase, phase velocity) over ``dt``,
  ``Q = integral_0^dt G(tau) [0 1]' q [0 1] G(tau)' dtau`` with ``G(tau) = [[1, tau], [0, 1]]``,
  evaluated by Gauss-Legendre quadrature (exact: the integrand is a polynomial of degree 2).
"""
import numpy as np


def basis_centers(n_basis):
    """Centres of ``n_basis`` Gaussian bumps evenly spread over phase [0, 1]."""
    return np.array([0.5]) if n_basis == 1 else np.linspace(0.0, 1.0, n_basis)


def basis_sigma(n_basis, width):
    """Standard deviation of each bump: the basis width, or the centre spacing by default."""
    if width is not None:
        return float(width)
    return 1.0 if n_basis == 1 else 1.0 / (n_basis - 1)


def basis_row(phase, n_basis, width):
    """``(Phi(phase), dPhi/dphase)``: the basis row vector and its derivative, each ``(B,)``."""
    c = basis_centers(n_basis)
    s = basis_sigma(n_basis, width)
    diff = phase - c
    phi = np.exp(-(diff ** 2) / (2.0 * s ** 2))
    return phi, -(diff / s ** 2) * phi


def white_acceleration_noise(dt, q):
    """Q of (phase, phase velocity) over ``dt`` for a white phase acceleration of density ``q``."""
    nodes, weights = np.polynomial.legendre.leggauss(3)
    taus = 0.5 * dt * (nodes + 1.0)              # [-1, 1] -> [0, dt]
    Q = np.zeros((2, 2))
    for tau, w in zip(taus, weights):
        g = np.array([tau, 1.0])                 # G(tau) @ [0, 1]': how the kick reaches the state
        Q += (0.5 * dt * w) * q * np.outer(g, g)
    return Q


def weight_blocks(model):
    """Start and stop of each DoF's weights in the weight vector (DoFs in order)."""
    out, start = [], 0
    for b in model.bases:
        out.append((start, start + int(b.n_basis)))
        start += int(b.n_basis)
    return out


class DenseEkf:
    def __init__(self, model, config):
        self.m = model
        self.cfg = config
        n = 2 + int(np.asarray(model.mean_w).shape[0])
        self.blocks = weight_blocks(model)
        assert self.blocks[-1][1] == n - 2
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
        Q[:2, :2] = white_acceleration_noise(dt, q)
        self.mu = G @ self.mu
        self.P = G @ self.P @ G.T + Q
        self.clip()

    def update(self, y):
        m = self.m
        n = self.mu.size
        obs = list(m.observed_idx)
        z = (np.asarray(y) - m.offset[obs]) / m.scale[obs]
        H = np.zeros((len(obs), n))
        h = np.zeros(len(obs))
        phase = self.mu[0]
        for k, d in enumerate(obs):
            lo, hi = self.blocks[d]
            phi, dphi = basis_row(phase, int(m.bases[d].n_basis), m.bases[d].width)
            w = self.mu[2 + lo:2 + hi]
            h[k] = phi @ w
            H[k, 0] = dphi @ w
            H[k, 2 + lo:2 + hi] = phi
        S = H @ self.P @ H.T + self.R
        self.innovation, self.innovation_cov = z - h, S   # for the log-likelihood tests
        K = self.P @ H.T @ np.linalg.inv(S)
        self.mu = self.mu + K @ (z - h)
        A = np.eye(n) - K @ H
        self.P = A @ self.P @ A.T + K @ self.R @ K.T
        self.clip()

    def clip(self):
        self.mu[0] = min(max(self.mu[0], 0.0), 1.0)
        self.mu[1] = max(self.mu[1], self.cfg.min_phase_velocity)

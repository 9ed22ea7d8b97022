"""Synthetic interactions with a known latent structure (tests and the README demo data)."""
import numpy as np


def make_demos(n_demos=40, n_obs=2, n_ctl=3, seed=0, base_len=100, len_jitter=0.2):
    """Controlled DoFs are linear functions of the observed DoFs' amplitudes.

    Each demo has an amplitude vector a (n_obs,); observed DoF i follows a phase ramp common to
    all demos (which makes the phase observable) plus a_i * bump_i(phase),
    controlled DoF j = sum_i M_ji a_i * ramp_j(phase). Lengths vary by +-len_jitter.
    Returns (demos, M, amplitudes).
    """
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n_ctl, n_obs))
    demos, amps = [], []
    for _ in range(n_demos):
        T = int(base_len * rng.uniform(1 - len_jitter, 1 + len_jitter))
        demos.append(sample_demo(T, rng.normal(1.0, 0.3, n_obs), M, rng))
        amps.append(demos[-1][1])
    return [d for d, _ in demos], M, np.array(amps)


def shape_obs(phase, i):
    return 0.5 * np.sin(np.pi * phase) * (1 + 0.3 * i)


def shape_ctl(phase, j):
    return 3 * phase ** 2 - 2 * phase ** 3 + 0.1 * j * np.sin(2 * np.pi * phase)


def sample_demo(T, a, M, rng=None, noise=0.01):
    rng = rng or np.random.default_rng(0)
    phase = np.linspace(0, 1, T)
    obs = np.stack([(1.0 + 0.2 * i) * phase + a[i] * shape_obs(phase, i) for i in range(len(a))],
                   axis=1)
    ctl_amp = M @ a
    ctl = np.stack([ctl_amp[j] * shape_ctl(phase, j) for j in range(len(ctl_amp))], axis=1)
    y = np.concatenate([obs, ctl], axis=1)
    return y + noise * rng.normal(size=y.shape), a


def write_csv_set(out, n_train=40, n_test=10, n_obs=2, n_ctl=3, seed=0):
    """Write ``train/*.csv`` and ``test/*.csv`` (no header; observed columns first).

    The small data set the README's first command trains and evaluates on, so that the
    project can run end to end with no outside data.
    """
    from pathlib import Path

    out = Path(out)
    demos, M, _ = make_demos(n_demos=n_train + n_test, n_obs=n_obs, n_ctl=n_ctl, seed=seed)
    for sub, chunk in (('train', demos[:n_train]), ('test', demos[n_train:])):
        (out / sub).mkdir(parents=True, exist_ok=True)
        for i, d in enumerate(chunk):
            np.savetxt(out / sub / f'demo{i:03d}.csv', d, delimiter=',', fmt='%.9g')
    return n_train, n_test

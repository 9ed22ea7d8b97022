"""The BIP model: a prior over basis weights, phase and phase velocity, learned from demonstrations.

Training follows the paper (Campbell et al., §III): each demonstration is decomposed onto
Gaussian bases over phase = t / T (Eq. 1), the prior mean is the mean weight vector (Eq. 7),
the phase-velocity prior comes from 1 / T_i (Eq. 8), and the prior covariance is block
diagonal between (phase, phase velocity) and the weights (Eq. 9).

The weight covariance is estimated from N demonstrations of B weights. With N < B (108 demos,
450 weights in the paper) the sample covariance is singular, so we shrink it towards its own
diagonal with the Ledoit-Wolf-type optimal intensity of Schäfer & Strimmer (2005, "target D":
diagonal, unequal variances), and add a small per-DoF ridge so that DoFs that never moved in
the demonstrations (constant muscles) keep a strictly positive variance.

The measurement noise is the basis-fit residual variance times ``noise_inflation``. Models
trained by ``bip-ros train`` (``bip_ros.core.tuning.train_tuned``) replace that hand-set factor
for the observed DoFs by a scale chosen by cross-validation across demonstrators, and carry
the chosen phase process noise (``phase_accel_noise``) and the cross-validation record
(``noise_tuning``); the filter uses both unless its config overrides them.

Model files are ``.npz`` archives holding plain arrays plus a JSON header; they are loaded with
``allow_pickle=False``. Format version 2 adds ``phase_accel_noise`` and ``noise_tuning`` to the
header; version 1 files still load (no tuned phase noise: the filter's default applies).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from .basis import GaussianBasis, fit_weights

FORMAT_NAME = 'bip_ros.model'
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)


class ModelError(ValueError):
    """A model file or a training set that cannot be used; the message is one line."""


@dataclass
class TrainingConfig:
    """Knobs of :meth:`BipModel.train`; saved with the model."""

    n_basis: int | Sequence[int] = 15
    width: float | Sequence[float | None] | None = None
    scale: bool = True                       # standardise each DoF (mean/std over all demos)
    fit_ridge: float = 1e-6                  # relative ridge of the per-demo weight fit
    cov_ridge: float = 1e-4                  # relative per-DoF ridge added to the weight prior
    shrinkage: float | None = None           # None: Schäfer-Strimmer optimal; else fixed in [0, 1]
    phase_std: float = 0.01                  # prior std of the initial phase
    min_phase_velocity_rel_std: float = 0.25  # floor of the phase-velocity prior std (x mean)
    min_noise_rel_std: float = 1e-3          # floor of the measurement noise std (x DoF std)
    # The basis-fit residuals underestimate the observation noise an EKF should assume
    # (linearisation error in phase, timing variability between demonstrations): their
    # variance is multiplied by this factor. 25 is only the fallback of an untuned
    # ``BipModel.train``; ``bip_ros.core.tuning.train_tuned`` (what ``bip-ros train`` runs)
    # chooses the factor of the observed DoFs by cross-validation unless it is given.
    noise_inflation: float = 25.0

    def to_dict(self) -> dict:
        def plain(v):
            return list(v) if isinstance(v, (list, tuple, np.ndarray)) else v
        return {k: plain(v) for k, v in self.__dict__.items()}


@dataclass
class BipModel:
    """Everything needed to run the filter: bases, scaling, prior, noise, names and units."""

    dof_names: list[str]
    units: list[str]
    observed_idx: np.ndarray            # (D_o,) DoF indices the filter is fed
    bases: list[GaussianBasis]          # one per DoF
    offset: np.ndarray                  # (D,) data = offset + scale * scaled
    scale: np.ndarray                   # (D,)
    mean_w: np.ndarray                  # (B,) prior weight mean, scaled units, DoF-major
    cov_w: np.ndarray                   # (B, B) prior weight covariance
    noise_var: np.ndarray               # (D,) measurement noise variance, scaled units
    phase_var: float
    phase_velocity_mean: float          # 1/s
    phase_velocity_var: float           # 1/s^2
    sample_rate_hz: float
    n_demos: int
    shrinkage: float
    training: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    phase_accel_noise: float | None = None   # tuned phase process noise (1/s^3); None: untuned
    noise_tuning: dict = field(default_factory=dict)   # how the noise was chosen (CV record)
    # the pressure chain's identified lag (``core.leadlag.LagModel.to_dict``; optional header
    # key ``control_lag``, ``bip-ros identify-lag``); empty: none (the plant model's is used)
    control_lag: dict = field(default_factory=dict)

    @property
    def lag(self):
        """The identified ``LagModel`` of the controlled DoFs, or None."""
        if not self.control_lag:
            return None
        from .leadlag import LagModel
        return LagModel.from_dict(self.control_lag)

    # ------------------------------------------------------------------ derived layout
    @property
    def n_dof(self) -> int:
        return len(self.dof_names)

    @property
    def n_weights(self) -> int:
        return int(self.mean_w.shape[0])

    @property
    def state_dim(self) -> int:
        return 2 + self.n_weights

    @property
    def controlled_idx(self) -> np.ndarray:
        mask = np.ones(self.n_dof, dtype=bool)
        mask[self.observed_idx] = False
        return np.flatnonzero(mask)

    @property
    def observed_names(self) -> list[str]:
        return [self.dof_names[i] for i in self.observed_idx]

    @property
    def controlled_names(self) -> list[str]:
        return [self.dof_names[i] for i in self.controlled_idx]

    def weight_slices(self) -> list[slice]:
        """Slice of each DoF's weights in the weight vector."""
        out, start = [], 0
        for b in self.bases:
            out.append(slice(start, start + b.n_basis))
            start += b.n_basis
        return out

    def weight_index(self, dofs: Sequence[int]) -> np.ndarray:
        slices = self.weight_slices()
        if len(dofs) == 0:
            return np.zeros(0, dtype=int)
        return np.concatenate([np.arange(slices[d].start, slices[d].stop) for d in dofs])

    def check_compatible(self, dof_names: Sequence[str] | None = None,
                         observed_names: Sequence[str] | None = None,
                         controlled_names: Sequence[str] | None = None) -> None:
        """Raise :class:`ModelError` naming the first mismatch with what the caller expects."""
        for what, mine, theirs in (('DoF', self.dof_names, dof_names),
                                   ('observed DoF', self.observed_names, observed_names),
                                   ('controlled DoF', self.controlled_names, controlled_names)):
            if theirs is None:
                continue
            theirs = list(theirs)
            if len(theirs) != len(mine):
                raise ModelError(f'model has {len(mine)} {what}s, expected {len(theirs)}')
            for i, (a, b) in enumerate(zip(mine, theirs)):
                if a != b:
                    raise ModelError(f'model {what} {i} is {a!r}, expected {b!r}')

    # ------------------------------------------------------------------ conversions
    def to_scaled(self, y: np.ndarray, dofs: np.ndarray | None = None) -> np.ndarray:
        dofs = slice(None) if dofs is None else dofs
        return (np.asarray(y, dtype=float) - self.offset[dofs]) / self.scale[dofs]

    def from_scaled(self, z: np.ndarray, dofs: np.ndarray | None = None) -> np.ndarray:
        dofs = slice(None) if dofs is None else dofs
        return self.offset[dofs] + self.scale[dofs] * z

    def mean_trajectory(self, n_samples: int = 100) -> np.ndarray:
        """The prior mean trajectory of every DoF, ``(n_samples, D)`` in data units."""
        phase = np.linspace(0.0, 1.0, n_samples)
        out = np.empty((n_samples, self.n_dof))
        for d, (b, sl) in enumerate(zip(self.bases, self.weight_slices())):
            out[:, d] = b.values(phase) @ self.mean_w[sl]
        return self.from_scaled(out)

    # ------------------------------------------------------------------ training
    @classmethod
    def train(cls, demos: Sequence[np.ndarray], observed: slice | Sequence[int],
              dof_names: Sequence[str] | None = None, units: Sequence[str] | None = None,
              sample_rate_hz: float = 30.0, config: TrainingConfig | None = None,
              info: dict | None = None, **overrides) -> 'BipModel':
        """Learn a model from demonstrations, each a ``(T_i, D)`` array sampled at ``sample_rate_hz``.

        ``observed`` names the DoFs fed to the filter at run time (a slice or indices); all
        others are controlled. Extra keyword arguments override fields of ``config``.
        """
        cfg = config or TrainingConfig()
        if overrides:
            cfg = TrainingConfig(**{**cfg.__dict__, **overrides})
        demos = [np.asarray(d, dtype=float) for d in demos]
        if not demos:
            raise ModelError('no demonstrations to train from')
        D = demos[0].shape[1] if demos[0].ndim == 2 else -1
        for i, d in enumerate(demos):
            if d.ndim != 2 or d.shape[1] != D:
                raise ModelError(f'demonstration {i} has shape {d.shape}, expected (T, {D})')
            if d.shape[0] < 3:
                raise ModelError(f'demonstration {i} has {d.shape[0]} samples, need at least 3')
            if not np.all(np.isfinite(d)):
                raise ModelError(f'demonstration {i} contains NaN or inf')
        if not (np.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise ModelError(f'sample rate must be positive, got {sample_rate_hz}')
        observed_idx = _as_indices(observed, D)
        if observed_idx.size == 0 or observed_idx.size == D:
            raise ModelError('need at least one observed and one controlled DoF')
        dof_names = list(dof_names) if dof_names is not None else [f'dof{i}' for i in range(D)]
        units = list(units) if units is not None else [''] * D
        if len(dof_names) != D or len(units) != D or len(set(dof_names)) != D:
            raise ModelError(f'need {D} unique DoF names and {D} units')
        bases = _bases_per_dof(cfg.n_basis, cfg.width, D)

        stacked = np.concatenate(demos, axis=0)
        if cfg.scale:
            offset = stacked.mean(axis=0)
            scale = stacked.std(axis=0)
            scale = np.where(scale > 1e-12 * np.maximum(np.abs(offset), 1.0), scale, 1.0)
        else:
            offset, scale = np.zeros(D), np.ones(D)

        # Weights per demonstration; DoFs sharing a basis are fitted in one solve.
        groups = _group_by_basis(bases)
        slices = _slices(bases)
        N = len(demos)
        W = np.empty((N, sum(b.n_basis for b in bases)))
        sq_resid = np.zeros(D)
        n_resid = 0
        for i, d in enumerate(demos):
            z = (d - offset) / scale
            phase = np.linspace(0.0, 1.0, d.shape[0])
            for basis, dofs in groups:
                w, r = fit_weights(phase, z[:, dofs], basis, cfg.fit_ridge)
                for j, dof in enumerate(dofs):
                    W[i, slices[dof]] = w[:, j]
                sq_resid[dofs] += np.sum(r * r, axis=0)
            n_resid += d.shape[0]
        mean_w = W.mean(axis=0)
        cov_w, lam = _shrunk_covariance(W, cfg.shrinkage)
        # Per-DoF ridge: relative to the DoF's own weight variance, with a floor tied to the
        # DoF's data scale so constant DoFs keep a (small) positive variance.
        for dof, sl in enumerate(slices):
            block_var = float(np.mean(np.diag(cov_w)[sl]))
            floor = (cfg.min_noise_rel_std * 10.0) ** 2
            ridge = cfg.cov_ridge * max(block_var, floor)
            idx = np.arange(sl.start, sl.stop)
            cov_w[idx, idx] += ridge
        cov_w = 0.5 * (cov_w + cov_w.T)

        if not (math.isfinite(cfg.noise_inflation) and cfg.noise_inflation > 0):
            raise ModelError(f'noise_inflation must be > 0, got {cfg.noise_inflation}')
        noise_var = np.maximum(sq_resid / n_resid, cfg.min_noise_rel_std ** 2) * cfg.noise_inflation
        durations = np.array([(d.shape[0] - 1) / sample_rate_hz for d in demos])
        rates = 1.0 / durations
        pv_mean = float(rates.mean())
        pv_var = float(rates.var(ddof=1)) if N > 1 else 0.0
        pv_var = max(pv_var, (cfg.min_phase_velocity_rel_std * pv_mean) ** 2)
        model = cls(dof_names=dof_names, units=units, observed_idx=observed_idx, bases=bases,
                    offset=offset, scale=scale, mean_w=mean_w, cov_w=cov_w, noise_var=noise_var,
                    phase_var=float(cfg.phase_std ** 2), phase_velocity_mean=pv_mean,
                    phase_velocity_var=pv_var, sample_rate_hz=float(sample_rate_hz), n_demos=N,
                    shrinkage=float(lam), training=cfg.to_dict(), info=dict(info or {}))
        model.validate()
        return model

    # ------------------------------------------------------------------ persistence
    def validate(self) -> None:
        """Check internal consistency; raise :class:`ModelError` naming the first problem."""
        D, B = self.n_dof, self.n_weights
        if len(self.units) != D or len(self.bases) != D or len(set(self.dof_names)) != D:
            raise ModelError('DoF names, units and bases must have one unique entry per DoF')
        if sum(b.n_basis for b in self.bases) != B:
            raise ModelError(f'bases add up to {sum(b.n_basis for b in self.bases)} weights, '
                             f'mean_w has {B}')
        for name, arr, shape in (('offset', self.offset, (D,)), ('scale', self.scale, (D,)),
                                 ('noise_var', self.noise_var, (D,)), ('mean_w', self.mean_w, (B,)),
                                 ('cov_w', self.cov_w, (B, B))):
            if arr.shape != shape:
                raise ModelError(f'{name} has shape {arr.shape}, expected {shape}')
            if not np.all(np.isfinite(arr)):
                raise ModelError(f'{name} contains NaN or inf')
        obs = self.observed_idx
        if obs.ndim != 1 or obs.size == 0 or obs.size >= D or np.any(obs < 0) or np.any(obs >= D) \
                or np.unique(obs).size != obs.size:
            raise ModelError(f'observed DoF indices {obs.tolist()} are not a proper subset of 0..{D - 1}')
        if np.any(self.scale <= 0) or np.any(self.noise_var <= 0):
            raise ModelError('scale and noise variance must be positive')
        for name, v in (('phase_var', self.phase_var), ('phase_velocity_var', self.phase_velocity_var),
                        ('phase_velocity_mean', self.phase_velocity_mean),
                        ('sample_rate_hz', self.sample_rate_hz)):
            if not (math.isfinite(v) and v > 0):
                raise ModelError(f'{name} must be positive, got {v}')
        q = self.phase_accel_noise
        if q is not None and not (math.isfinite(q) and q >= 0):
            raise ModelError(f'phase_accel_noise must be a finite number >= 0, got {q}')
        if self.control_lag:
            try:
                n_lag = self.lag.n
            except (KeyError, TypeError, ValueError) as exc:
                raise ModelError(f'control_lag: {exc}') from None
            if n_lag != len(self.controlled_idx):
                raise ModelError(f'control_lag has {n_lag} muscles, the model controls '
                                 f'{len(self.controlled_idx)}')
        if not np.allclose(self.cov_w, self.cov_w.T, rtol=1e-10, atol=1e-12):
            raise ModelError('cov_w is not symmetric')
        try:
            np.linalg.cholesky(self.cov_w)
        except np.linalg.LinAlgError:
            raise ModelError('cov_w is not positive definite') from None

    def header(self) -> dict:
        return {
            'format': FORMAT_NAME, 'format_version': FORMAT_VERSION,
            'dof_names': self.dof_names, 'units': self.units,
            'observed_idx': [int(i) for i in self.observed_idx],
            'bases': [b.to_dict() for b in self.bases],
            'phase_var': self.phase_var, 'phase_velocity_mean': self.phase_velocity_mean,
            'phase_velocity_var': self.phase_velocity_var, 'sample_rate_hz': self.sample_rate_hz,
            'n_demos': self.n_demos, 'shrinkage': self.shrinkage,
            'training': self.training, 'info': self.info,
            'phase_accel_noise': self.phase_accel_noise, 'noise_tuning': self.noise_tuning,
            **({'control_lag': self.control_lag} if self.control_lag else {}),
        }

    def save(self, path: str | Path) -> Path:
        """Write the model to exactly ``path`` (no extension added)."""
        return write_npz(path, self.header(), self.arrays())

    def arrays(self) -> dict[str, np.ndarray]:
        """The model's arrays as saved (everything else is in :meth:`header`)."""
        return {'offset': self.offset, 'scale': self.scale, 'mean_w': self.mean_w,
                'cov_w': self.cov_w, 'noise_var': self.noise_var}

    @classmethod
    def load(cls, path: str | Path) -> 'BipModel':
        """Load and validate a model file; any problem is a one-line :class:`ModelError`."""
        path = Path(path)
        header, arrays = read_npz(path)
        if not isinstance(header, dict) or header.get('format') != FORMAT_NAME:
            raise ModelError(f'{path}: not a bip_ros model file (format {header.get("format")!r})'
                             if isinstance(header, dict) else f'{path}: bad model header')
        version = header.get('format_version')
        if version not in READABLE_VERSIONS:
            raise ModelError(f'{path}: model format version {version!r}, this bip_ros reads '
                             f'versions {", ".join(map(str, READABLE_VERSIONS))}')
        return cls.from_parts(header, arrays, str(path))

    @classmethod
    def from_parts(cls, header: dict, arrays: dict[str, np.ndarray], source: str) -> 'BipModel':
        """A validated model from a :meth:`header` and its :meth:`arrays` (``source`` names
        them in a :class:`ModelError`); what :meth:`load` and a primitive library use."""
        path = source
        missing = sorted({'offset', 'scale', 'mean_w', 'cov_w', 'noise_var'} - arrays.keys())
        if missing:
            raise ModelError(f'{path}: model file lacks {", ".join(missing)}')
        try:
            model = cls(
                dof_names=[str(n) for n in header['dof_names']],
                units=[str(u) for u in header['units']],
                observed_idx=np.asarray(header['observed_idx'], dtype=int),
                bases=[GaussianBasis.from_dict(b) for b in header['bases']],
                offset=arrays['offset'].astype(float), scale=arrays['scale'].astype(float),
                mean_w=arrays['mean_w'].astype(float), cov_w=arrays['cov_w'].astype(float),
                noise_var=arrays['noise_var'].astype(float),
                phase_var=float(header['phase_var']),
                phase_velocity_mean=float(header['phase_velocity_mean']),
                phase_velocity_var=float(header['phase_velocity_var']),
                sample_rate_hz=float(header['sample_rate_hz']), n_demos=int(header['n_demos']),
                shrinkage=float(header['shrinkage']), training=dict(header.get('training', {})),
                info=dict(header.get('info', {})),
                phase_accel_noise=(None if header.get('phase_accel_noise') is None
                                   else float(header['phase_accel_noise'])),
                noise_tuning=dict(header.get('noise_tuning') or {}),
                control_lag=dict(header.get('control_lag') or {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise ModelError(f'{path}: bad model header field ({type(exc).__name__}: {exc})') from None
        try:
            model.validate()
        except ModelError as exc:
            raise ModelError(f'{path}: {exc}') from None
        return model


# ---------------------------------------------------------------------- helpers
def write_npz(path: str | Path, header: dict, arrays: dict[str, np.ndarray]) -> Path:
    """Write ``header`` (JSON with sorted keys, as the uint8 array ``header``) and ``arrays``
    to exactly ``path``, through ``<path>.tmp`` and a rename: the one writer of model and
    library files (:mod:`bip_ros.core.library`)."""
    path = Path(path)
    raw = json.dumps(header, sort_keys=True).encode()
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'wb') as fh:
        np.savez(fh, header=np.frombuffer(raw, dtype=np.uint8), **arrays)
    tmp.replace(path)
    return path


def read_npz(path: Path) -> tuple[object, dict[str, np.ndarray]]:
    """The parsed JSON header and every array of a model or library file (no pickles); any
    problem reading it is a one-line :class:`ModelError`. The format is the caller's to check."""
    if not path.is_file():
        raise ModelError(f'{path}: no such model file')
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.array(data[k]) for k in data.files}
    except Exception as exc:  # noqa: BLE001 - zip/npy errors of every kind
        raise ModelError(f'{path}: not a bip_ros model file ({type(exc).__name__}: '
                         f'{str(exc).splitlines()[0] if str(exc) else "unreadable"})') from None
    if 'header' not in arrays:
        raise ModelError(f'{path}: model file lacks header')
    return read_header(arrays['header'], path), arrays


def read_header(raw: np.ndarray, source) -> object:
    """The JSON header stored as a uint8 array; :class:`ModelError` when it does not parse."""
    try:
        return json.loads(np.asarray(raw).astype(np.uint8).tobytes().decode())
    except (ValueError, UnicodeDecodeError):
        raise ModelError(f'{source}: model header is not valid JSON') from None


def _as_indices(observed: slice | Sequence[int], D: int) -> np.ndarray:
    if isinstance(observed, slice):
        idx = np.arange(D)[observed]
    else:
        idx = np.asarray(list(observed), dtype=int)
        if np.any(idx < 0) or np.any(idx >= D):
            raise ModelError(f'observed DoF indices {idx.tolist()} out of range 0..{D - 1}')
        if np.unique(idx).size != idx.size:
            raise ModelError(f'observed DoF indices {idx.tolist()} repeat')
    return np.sort(idx)


def _bases_per_dof(n_basis, width, D: int) -> list[GaussianBasis]:
    counts = list(n_basis) if isinstance(n_basis, (list, tuple, np.ndarray)) else [n_basis] * D
    widths = list(width) if isinstance(width, (list, tuple, np.ndarray)) else [width] * D
    if len(counts) != D or len(widths) != D:
        raise ModelError(f'per-DoF basis counts/widths need {D} entries')
    try:
        return [GaussianBasis(int(c), None if w is None else float(w)) for c, w in zip(counts, widths)]
    except ValueError as exc:
        raise ModelError(str(exc)) from None


def _slices(bases: Sequence[GaussianBasis]) -> list[slice]:
    out, start = [], 0
    for b in bases:
        out.append(slice(start, start + b.n_basis))
        start += b.n_basis
    return out


def _group_by_basis(bases: Sequence[GaussianBasis]) -> list[tuple[GaussianBasis, list[int]]]:
    groups: dict[GaussianBasis, list[int]] = {}
    for d, b in enumerate(bases):
        groups.setdefault(b, []).append(d)
    return list(groups.items())


def _shrunk_covariance(W: np.ndarray, shrinkage: float | None) -> tuple[np.ndarray, float]:
    """Sample covariance of the rows of ``W`` shrunk towards its diagonal.

    Intensity (Schäfer & Strimmer 2005, target D):
    ``lambda = sum_{i!=j} Var(s_ij) / sum_{i!=j} s_ij^2``, clipped to [0, 1].
    """
    N = W.shape[0]
    X = W - W.mean(axis=0)
    if N < 2:
        S = np.zeros((W.shape[1], W.shape[1]))
        return S, 1.0
    S = X.T @ X / (N - 1)
    if shrinkage is None:
        X2 = X * X
        # sum_k (x_ki x_kj - mean_k(x_ki x_kj))^2 = sum_k x_ki^2 x_kj^2 - N * mean^2
        mean_prod = S * (N - 1) / N
        var_s = (X2.T @ X2 - N * mean_prod ** 2) * N / (N - 1) ** 3
        off = ~np.eye(S.shape[0], dtype=bool)
        denom = float(np.sum(S[off] ** 2))
        lam = 1.0 if denom <= 0 else float(np.clip(np.sum(var_s[off]) / denom, 0.0, 1.0))
    else:
        lam = float(shrinkage)
        if not 0.0 <= lam <= 1.0:
            raise ModelError(f'shrinkage must lie in [0, 1], got {lam}')
    out = (1.0 - lam) * S
    out[np.diag_indices_from(out)] = np.diag(S)
    return out, lam

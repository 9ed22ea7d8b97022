"""The content of one demonstration or test interaction, as streams with their own time bases."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .timeseries import resample


@dataclass
class Recording:
    """One interaction: the human hand and the robot's pressures, each stream with its own stamps.

    Times are seconds (any common origin, usually the start of the interaction); positions are
    metres in the robot base frame (REP-103: x forward, y left, z up); pressures are gauge Pa.
    ``info`` carries descriptive facts (participant, trajectory id, repetition, speed, ...) as
    strings; it is what a bag stores in its metadata ``custom_data``.
    """

    hand_t: np.ndarray          # (N,) s
    hand: np.ndarray            # (N, 3) m
    reference_t: np.ndarray     # (M,) s
    reference: np.ndarray       # (M, n_muscles) Pa, setpoints handed to the driver
    state_t: np.ndarray         # (K,) s
    state: np.ndarray           # (K, n_muscles) Pa, measured pressures
    muscle_names: list[str]
    info: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, t, x, width in (
            ('hand', self.hand_t, self.hand, 3),
            ('reference', self.reference_t, self.reference, len(self.muscle_names)),
            ('state', self.state_t, self.state, len(self.muscle_names)),
        ):
            t = np.asarray(t, dtype=float)
            x = np.asarray(x, dtype=float)
            if t.ndim != 1 or x.ndim != 2 or x.shape != (t.shape[0], width):
                raise ValueError(
                    f'recording stream {name!r}: expected times (N,) and values (N, {width}), '
                    f'got {t.shape} and {x.shape}')
            setattr(self, f'{name}_t' if name != 'hand' else 'hand_t', t)
            setattr(self, name, x)
        self.info = {str(k): str(v) for k, v in self.info.items()}

    def to_array(self, rate_hz: float = 30.0, controlled: str = 'state') -> np.ndarray:
        """``(T, 3 + n_muscles)``: hand xyz then ``state`` (or ``reference``) pressures.

        Resampled at ``rate_hz`` on the hand's time base over the overlap of both streams,
        the same convention as :func:`bip_ros.io.bags.load_demonstration`. Samples where the
        hand is NaN (tracking dropouts) are interpolated over.
        """
        if controlled not in ('state', 'reference'):
            raise ValueError(f"controlled must be 'state' or 'reference', got {controlled!r}")
        t_c, x_c = (self.state_t, self.state) if controlled == 'state' else \
            (self.reference_t, self.reference)
        _, out = resample({'hand': (self.hand_t, self.hand), 'ctl': (t_c, x_c)}, rate_hz,
                          reference='hand')
        return np.hstack([out['hand'], out['ctl']])

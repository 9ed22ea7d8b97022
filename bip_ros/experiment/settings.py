"""The experiment's fixed choices: protocol sizes, thresholds, groups and their labels."""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ['ProtocolSize', 'FULL', 'QUICK', 'TTC_WINDOW_S', 'TTC_THRESHOLD_M2',
           'TTC_THRESHOLD_MPA2', 'SIGNIFICANCE', 'PHASE_TOLERANCE', 'SPEEDS', 'MOVING', 'PERIODS',
           'PERIOD_LABEL', 'PERIOD_COLOR', 'STATIC_SPEED', 'INFERENCE_STEP', 'PAPER_REPLAN_HZ', 'N_PREVIOUS',
           'CORR_WINDOW', 'RATE_HZ']

RATE_HZ = 30.0               # hand rate of every simulated interaction
TTC_WINDOW_S = 2.0
TTC_THRESHOLD_M2 = 1e-3      # variance threshold of every hand DoF (m^2), paper: "0.001 m"
TTC_THRESHOLD_MPA2 = 1e-3    # variance threshold of every muscle (MPa^2), paper: "0.001 MPa"
SIGNIFICANCE = 0.05
PHASE_TOLERANCE = 0.10       # "about the same" phase: medians within this of normal's
SPEEDS = ('fast', 'normal', 'slow', 'none')
MOVING = ('fast', 'normal', 'slow')
PERIODS = ('before', 'moving', 'after')
PERIOD_LABEL = {'before': 'before move', 'moving': 'moving', 'after': 'after move'}
PERIOD_COLOR = {'before': 'tab:red', 'moving': 'tab:green', 'after': 'tab:blue'}
STATIC_SPEED = 'normal'
INFERENCE_STEP = 16          # the 17th inference step (0-based index) ...
PAPER_REPLAN_HZ = 3.0        # ... at the paper's re-plan rate: 16 / 3 Hz = 5.3 s in
N_PREVIOUS = 15
CORR_WINDOW = 30             # sliding Pearson window: 1 s at 30 Hz


@dataclass(frozen=True)
class ProtocolSize:
    """How big each part of the experiment is."""

    n_trajectories: int = 12
    n_train_participants: int = 3
    n_train_repetitions: int = 3
    n_trained: int = 3
    n_new: int = 5
    n_repetitions: int = 2
    pause_s: float = 2.0
    duration_s: float = 10.0


FULL = ProtocolSize()
QUICK = ProtocolSize(n_trajectories=12, n_train_participants=1, n_train_repetitions=1,
                     n_trained=1, n_new=1, n_repetitions=1)

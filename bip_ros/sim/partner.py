"""Simulated human partner: a right hand tracked at 30 Hz that reaches to shake the robot's hand.

After an optional initial pause and a reaction delay the hand makes a minimum-jerk reach
(quintic, bell-shaped speed; Flash & Hogan 1985) from its rest position. Two modes:

- ``follow`` (training, the robot runs open loop): the human watches the robot hand and
  aims at where it is heading, ``robot_hand + anticipation_s * robot_velocity +
  contact_offset``, re-planning a minimum-jerk segment from the current state every sample
  (the remaining time never drops below ``min_replan_s``, so a late robot is still followed).
  The reaction delay counts from the moment the robot hand has moved ``motion_threshold_m``.
- ``lead`` (BIP tests): the human picks their own end point ``goal`` and the robot follows.
  The delay counts from the start (go signal) plus ``pause_s``.

Speeds ``fast``/``normal``/``slow`` scale the participant's normal reach duration; ``none``
means no movement at all (only tracking noise). Samples carry Gaussian tracking noise and,
with ``dropout_probability``, tracking losses (NaN rows).
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from bip_ros.params import load_node, node_spec
from bip_ros.params.nodes.sim_partner import SPEEDS
from bip_ros.sim.repertoire import DEFAULT_INTERACTION, check_interaction, interaction_kind

__all__ = ['SPEEDS', 'PartnerConfig', 'PartnerParams', 'Partner', 'make_participants',
           'min_jerk_coefficients', 'lead_goal', 'partner_to_dict', 'partner_from_dict']


@dataclass(frozen=True)
class PartnerConfig:
    """Population-level settings: the ``sim_partner`` parameters of the same names
    (``bip_ros.params.nodes.sim_partner``, shipped in ``config/sim_partner.yaml``)."""

    rate_hz: float
    rest_hand_xyz: tuple[float, float, float]
    posture_offset_std_m: float
    normal_duration_range_s: tuple[float, float]
    speed_factor_range: tuple[float, float]
    reaction_delay_range_s: tuple[float, float]
    speed_scale_fast: float
    speed_scale_normal: float
    speed_scale_slow: float
    noise_std_range_m: tuple[float, float]
    dropout_probability: float
    contact_offset_xyz: tuple[float, float, float]
    anticipation_s: float
    motion_threshold_m: float
    lead_goal_min_xyz: tuple[float, float, float]
    lead_goal_max_xyz: tuple[float, float, float]

    @classmethod
    def from_params(cls, params: dict[str, Any]) -> 'PartnerConfig':
        """The population settings among ``params`` (sim_partner names; others ignored)."""
        return cls(**{f.name: tuple(params[f.name]) if isinstance(params[f.name], list)
                      else params[f.name] for f in fields(cls)})

    @classmethod
    def defaults(cls) -> 'PartnerConfig':
        """The shipped population settings (the spec defaults, no file read)."""
        return cls.from_params(node_spec('sim_partner').defaults())

    @classmethod
    def load(cls, path: str | Path | None = None) -> 'PartnerConfig':
        """The shipped settings, or those of the ``sim_partner`` params file ``path``."""
        return cls.from_params(load_node('sim_partner', path))

    def speed_scale(self, speed: str) -> float:
        if speed not in SPEEDS or speed == 'none':
            raise ValueError(f'speed must be one of fast, normal, slow (got {speed!r})')
        return float(getattr(self, f'speed_scale_{speed}'))


@dataclass(frozen=True)
class PartnerParams:
    """One participant."""

    participant: str
    normal_duration_s: float = 2.0
    speed_factor: float = 1.0
    reaction_delay_s: float = 0.3
    posture_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    noise_std_m: float = 0.003
    dropout_probability: float = 0.0
    seed: int = 0
    config: PartnerConfig = field(default_factory=PartnerConfig.defaults)

    @property
    def rest_hand(self) -> np.ndarray:
        return np.asarray(self.config.rest_hand_xyz) + np.asarray(self.posture_offset)

    def reach_duration(self, speed: str) -> float:
        """Duration (s) of this participant's reach at ``speed`` (fast/normal/slow)."""
        return self.normal_duration_s * self.speed_factor * self.config.speed_scale(speed)


def make_participants(n: int, seed: int = 0, config: PartnerConfig | None = None,
                      prefix: str = 'P') -> list[PartnerParams]:
    """``n`` participants drawn from ``config``; participant ``i`` depends only on
    ``(seed, i)``, so the first participants of a larger set equal a smaller set's."""
    cfg = config if config is not None else PartnerConfig.load()
    out = []
    for i in range(n):
        rng = np.random.default_rng([seed, i])
        out.append(PartnerParams(
            participant=f'{prefix}{i + 1:02d}',
            normal_duration_s=float(rng.uniform(*cfg.normal_duration_range_s)),
            speed_factor=float(rng.uniform(*cfg.speed_factor_range)),
            reaction_delay_s=float(rng.uniform(*cfg.reaction_delay_range_s)),
            posture_offset=tuple(float(v) for v in cfg.posture_offset_std_m
                                 * rng.standard_normal(3)),
            noise_std_m=float(rng.uniform(*cfg.noise_std_range_m)),
            dropout_probability=float(cfg.dropout_probability),
            seed=int(rng.integers(2**31)),
            config=cfg))
    return out


def min_jerk_coefficients(x0: np.ndarray, v0: np.ndarray, a0: np.ndarray, xf: np.ndarray,
                          duration: float) -> np.ndarray:
    """Quintic coefficients (6, dim), lowest order first, from state (x0, v0, a0) to rest at
    ``xf`` after ``duration`` s (zero final velocity and acceleration)."""
    t = float(duration)
    h = np.asarray(xf, float) - x0
    c3 = (20 * h - 12 * v0 * t - 3 * a0 * t**2) / (2 * t**3)
    c4 = (-30 * h + 16 * v0 * t + 3 * a0 * t**2) / (2 * t**4)
    c5 = (12 * h - 6 * v0 * t - a0 * t**2) / (2 * t**5)
    return np.stack([np.asarray(x0, float), v0, a0 / 2, c3, c4, c5])


def _eval(c: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = np.array([1, t, t**2, t**3, t**4, t**5])
    dp = np.array([0, 1, 2 * t, 3 * t**2, 4 * t**3, 5 * t**4])
    ddp = np.array([0, 0, 2, 6 * t, 12 * t**2, 20 * t**3])
    return p @ c, dp @ c, ddp @ c


class Partner:
    """One interaction of one participant; call ``sample(t, robot_hand)`` at 30 Hz."""

    def __init__(self, params: PartnerParams, speed: str = 'normal', mode: str = 'follow',
                 goal: np.ndarray | None = None, pause_s: float = 0.0,
                 seed: int | None = None, min_replan_s: float = 0.25,
                 interaction: str = DEFAULT_INTERACTION) -> None:
        if speed not in SPEEDS:
            raise ValueError(f'speed must be one of {", ".join(SPEEDS)} (got {speed!r})')
        if mode not in ('follow', 'lead'):
            raise ValueError(f'mode must be follow or lead (got {mode!r})')
        if mode == 'lead' and goal is None and speed != 'none':
            raise ValueError('lead mode needs a goal (the participant\'s own end point)')
        self.params = params
        self.speed = speed
        self.mode = mode
        self.interaction = check_interaction(interaction)   # sim.repertoire: where hands meet
        offset = interaction_kind(interaction).contact_offset_xyz
        self._contact_offset = np.asarray(params.config.contact_offset_xyz if offset is None
                                          else offset, float)
        self.goal = None if goal is None else np.asarray(goal, float).reshape(3)
        self.pause_s = float(pause_s)
        self.min_replan_s = float(min_replan_s)
        self.seed = None if seed is None else int(seed)   # None: the participant's own seed
        self.duration_s = params.reach_duration(speed) if speed != 'none' else float('inf')
        self._rng = np.random.default_rng(params.seed if seed is None else seed)
        self.reset()

    def reset(self) -> None:
        self._x = self.params.rest_hand.copy()
        self._v = np.zeros(3)
        self._a = np.zeros(3)
        self._t: float | None = None
        self._robot_first: np.ndarray | None = None
        self._robot_prev: tuple[float, np.ndarray] | None = None
        self._robot_vel = np.zeros(3)
        self.onset_time: float | None = None
        if self.mode == 'lead' and self.speed != 'none':
            self.onset_time = self.pause_s + self.params.reaction_delay_s
            self._coef = min_jerk_coefficients(self._x, self._v, self._a, self.goal,
                                               self.duration_s)

    @property
    def true_position(self) -> np.ndarray:
        return self._x.copy()

    @property
    def end_time(self) -> float | None:
        """Planned end of the reach (s), once the onset is known."""
        return None if self.onset_time is None else self.onset_time + self.duration_s

    def _watch_robot(self, t: float, robot_hand: np.ndarray | None) -> None:
        if robot_hand is None:
            return
        rh = np.asarray(robot_hand, float)
        if self._robot_first is None:
            self._robot_first = rh.copy()
        if self._robot_prev is not None and t > self._robot_prev[0]:
            self._robot_vel = (rh - self._robot_prev[1]) / (t - self._robot_prev[0])
        self._robot_prev = (t, rh.copy())
        if (self.onset_time is None and self.speed != 'none' and t >= self.pause_s
                and np.linalg.norm(rh - self._robot_first) > self.params.config.motion_threshold_m):
            self.onset_time = t + self.params.reaction_delay_s

    def _advance(self, t: float) -> None:
        """Move the true hand state to time ``t``."""
        if self.onset_time is None or t <= self.onset_time:
            self._t = t
            return
        if self.mode == 'lead':
            tau = min(t - self.onset_time, self.duration_s)
            self._x, self._v, self._a = _eval(self._coef, tau)
            self._t = t
            return
        t_from = max(self._t if self._t is not None else t, self.onset_time)
        dt = t - t_from
        if dt <= 0 or self._robot_prev is None:
            self._t = t
            return
        cfg = self.params.config
        goal = (self._robot_prev[1] + cfg.anticipation_s * self._robot_vel
                + self._contact_offset)
        remaining = max(self.onset_time + self.duration_s - t_from, self.min_replan_s)
        coef = min_jerk_coefficients(self._x, self._v, self._a, goal, remaining)
        self._x, self._v, self._a = _eval(coef, min(dt, remaining))
        self._t = t

    def sample(self, t: float, robot_hand: np.ndarray | None = None) -> np.ndarray:
        """The tracked hand (3,) at time ``t`` (s, increasing); NaN when tracking drops out.

        ``robot_hand`` is the robot hand position the human sees at ``t`` (follow mode).
        """
        if self.mode == 'follow':
            self._advance(t)          # plan with what was seen before t ...
            self._watch_robot(t, robot_hand)  # ... then look again
        else:
            self._advance(t)
        if self._rng.random() < self.params.dropout_probability:
            return np.full(3, np.nan)
        return self._x + self.params.noise_std_m * self._rng.standard_normal(3)

    def with_speed(self, speed: str) -> 'Partner':
        """A fresh partner of the same participant and mode at another speed."""
        return Partner(self.params, speed, self.mode, self.goal, self.pause_s,
                       interaction=self.interaction)


def lead_goal(config: PartnerConfig, rng: np.random.Generator,
              interaction: str = DEFAULT_INTERACTION) -> np.ndarray:
    """A participant's own end point of ``interaction``, uniform in its box (the handshake's
    is the configured ``lead_goal_*_xyz``; the others are ``sim.repertoire``'s)."""
    kind = interaction_kind(interaction)
    if kind.lead_goal_min_xyz is None:
        return rng.uniform(config.lead_goal_min_xyz, config.lead_goal_max_xyz)
    return rng.uniform(kind.lead_goal_min_xyz, kind.lead_goal_max_xyz)



def partner_to_dict(partner: Partner) -> dict:
    """Everything that defines ``partner`` (participant, population config, speed, mode, goal,
    pause, seed) as plain JSON-able values; :func:`partner_from_dict` rebuilds an equal one."""
    from dataclasses import asdict
    return {'params': asdict(partner.params), 'speed': partner.speed, 'mode': partner.mode,
            'goal': None if partner.goal is None else [float(v) for v in partner.goal],
            'pause_s': partner.pause_s, 'seed': partner.seed,
            'min_replan_s': partner.min_replan_s, 'interaction': partner.interaction}


def partner_from_dict(d: dict) -> Partner:
    """The inverse of :func:`partner_to_dict`; raises ``ValueError`` on a bad description."""
    try:
        raw = dict(d['params'])
        cfg = {k: (tuple(v) if isinstance(v, list) else v)
               for k, v in dict(raw.pop('config')).items()}
        unknown = set(cfg) - set(PartnerConfig.__dataclass_fields__)
        unknown |= set(raw) - set(PartnerParams.__dataclass_fields__)
        if unknown:
            raise ValueError(f'unknown fields {sorted(unknown)}')
        raw['posture_offset'] = tuple(float(v) for v in raw['posture_offset'])
        params = PartnerParams(**raw, config=PartnerConfig(**cfg))
        goal = d.get('goal')
        return Partner(params, str(d.get('speed', 'normal')), str(d.get('mode', 'lead')),
                       goal=None if goal is None else np.asarray(goal, float),
                       pause_s=float(d.get('pause_s', 0.0)), seed=d.get('seed'),
                       min_replan_s=float(d.get('min_replan_s', 0.25)),
                       interaction=str(d.get('interaction', DEFAULT_INTERACTION)))
    except (KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f'bad partner description: {exc!r}') from None

"""The paper's protocols (§IV-A) on the simulator, producing ``Recording`` objects.

Every interaction goes through ``run_interactions``: a robot policy is asked for pressure
references at 10 Hz from the hand samples seen so far, the references are held and tracked
by the per-muscle PID + plant at 500 Hz (the driver's PID and valve clamp,
``PidController.for_muscles``), the partner is sampled at 30 Hz while seeing the
robot hand. Training and the static tests use an ``OpenLoopPolicy``; a BIP closed loop plugs
in as any callable ``policy(t, hand_t, hand) -> (n_muscles,) Pa``.

Recorded streams: ``/human/right_hand`` at 30 Hz (``hand``), ``/pam/reference`` at the
policy rate (``reference``), ``/pam/state`` at 100 Hz (``state``, measured pressures).
Several interactions are simulated as one batch (their muscles stacked in one plant), which
is what makes the 108 training demonstrations fast.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Sequence

import numpy as np

from bip_ros.params import MuscleSet
from bip_ros.control.limits import clamp_valve
from bip_ros.control.pid import PidController, PidGains
from bip_ros.io.recording import Recording
from bip_ros.io.trajectory_library import ramp
from bip_ros.sim.partner import (SPEEDS, Partner, PartnerConfig, PartnerParams, lead_goal,
                                 make_participants)
from bip_ros.sim.plant import PamPlant, PlantParams
from bip_ros.sim.repertoire import DEFAULT_INTERACTION, interaction_kind
from bip_ros.sim.robot import RobotModel

__all__ = ['RobotPolicy', 'OpenLoopPolicy', 'Simulator', 'run_interaction', 'run_interactions',
           'TRAINING_END_POINTS', 'STATIC_TEST_END_POINTS', 'end_pressures',
           'training_trajectories',
           'training_set', 'static_test_set', 'bip_test_partners', 'static_lead_test_set']

RobotPolicy = Callable[[float, np.ndarray, np.ndarray], np.ndarray]
"""``policy(t, hand_t (k,), hand (k, 3)) -> reference (n_muscles,) Pa``, called at 10 Hz
with every hand sample stamped up to ``t`` (rows may be NaN on tracking dropouts)."""

# handshake robot hand end points (m, base frame) spread over the reach: 2 x 2 x 3 grid;
# the other interactions' are in sim.repertoire
TRAINING_END_POINTS = interaction_kind('handshake').training_end_points
STATIC_TEST_END_POINTS = interaction_kind('handshake').static_test_end_points


@dataclass(frozen=True)
class OpenLoopPolicy:
    """Linear interpolation from ``start`` to ``end`` pressures over ``[t_start, t_start +
    ramp_s]``, constant before and after (the paper's hand-crafted trajectories)."""

    start: np.ndarray
    end: np.ndarray
    t_start: float = 1.0
    ramp_s: float = 3.0

    def __call__(self, t: float, hand_t: np.ndarray | None = None,
                 hand: np.ndarray | None = None) -> np.ndarray:
        return ramp(t, self.start, self.end, self.t_start, self.ramp_s)


@dataclass
class Simulator:
    """The robot side: muscle set, hand model, plant and driver gains (loaded once)."""

    muscles: MuscleSet
    robot: RobotModel
    plant: PlantParams
    gains: PidGains

    @classmethod
    def load(cls, seed: int = 0) -> 'Simulator':
        muscles = MuscleSet.load()
        return cls(muscles, RobotModel(muscles, seed=seed), PlantParams.load(), PidGains.load())


def run_interactions(partners: Sequence[Partner], policies: Sequence[RobotPolicy],
                     duration_s: float = 10.0, sim: Simulator | None = None, seed: int = 0,
                     infos: Sequence[dict] | None = None, plant_rate_hz: float | None = None,
                     policy_rate_hz: float = 10.0, hand_rate_hz: float = 30.0,
                     state_rate_hz: float = 100.0, progress: bool = False,
                     truth: list | None = None) -> list[Recording]:
    """Simulate ``len(partners)`` interactions side by side; one ``Recording`` each.

    ``truth``, a list, receives one (K, n_muscles) array per interaction: the plant's true
    (noise-free) pressure at the ``state`` stamps, for metrics that must not count the
    sensor noise."""
    if len(partners) != len(policies):
        raise ValueError('need one policy per partner')
    sim = sim if sim is not None else Simulator.load()
    b, n = len(partners), sim.muscles.n
    rate = plant_rate_hz or sim.plant.rate_hz
    dt = 1.0 / rate
    n_steps = int(round(duration_s * rate))
    state_every = max(1, int(round(rate / state_rate_hz)))
    rest = np.tile(sim.muscles.rest_pa, b)
    plant = PamPlant(sim.plant, n=b * n, p0=rest, seed=seed)
    pid = PidController.for_muscles(sim.gains, np.tile(sim.muscles.max_pa, b))  # the driver's
    pid.reset(rest)
    meas = plant.measure()
    ref = rest.copy()
    hand_t: list[float] = []
    hands: list[list[np.ndarray]] = [[] for _ in range(b)]
    ref_t: list[float] = []
    refs: list[np.ndarray] = []
    st_t: list[float] = []
    states: list[np.ndarray] = []
    trues: list[np.ndarray] = []
    next_hand = next_ref = 0
    eps = 1e-9
    steps = range(n_steps)
    if progress:
        from tqdm import tqdm
        steps = tqdm(steps, desc=f'simulating {b} interaction(s)', unit='step')
    for i in steps:
        t = i * dt
        if t + eps >= next_hand / hand_rate_hz:
            th = next_hand / hand_rate_hz
            robot_hands = sim.robot.hand_position(plant.true_pressure.reshape(b, n))
            hand_t.append(th)
            for k, partner in enumerate(partners):
                hands[k].append(partner.sample(th, robot_hands[k]))
            next_hand += 1
        if t + eps >= next_ref / policy_rate_hz:
            tr = next_ref / policy_rate_hz
            ht = np.asarray(hand_t)
            ref = np.concatenate([
                np.clip(np.asarray(pol(tr, ht, np.asarray(hands[k]).reshape(-1, 3)), float),
                        sim.muscles.min_pa, sim.muscles.max_pa)
                for k, pol in enumerate(policies)])
            ref_t.append(tr)
            refs.append(ref)
            next_ref += 1
        if i % state_every == 0:
            st_t.append(t)
            states.append(meas)
            if truth is not None:
                trues.append(plant.true_pressure)
        meas = plant.step(clamp_valve(pid.step(ref, meas, dt), pid.valve_lo, pid.valve_hi), dt)
    names = list(sim.muscles.names)
    ref_arr = np.asarray(refs).reshape(len(ref_t), b, n)
    st_arr = np.asarray(states).reshape(len(st_t), b, n)
    if truth is not None:
        tr_arr = np.asarray(trues).reshape(len(st_t), b, n)
        truth.extend(tr_arr[:, k].copy() for k in range(b))
    out = []
    for k in range(b):
        out.append(Recording(np.asarray(hand_t), np.asarray(hands[k]), np.asarray(ref_t),
                             ref_arr[:, k], np.asarray(st_t), st_arr[:, k], names,
                             dict(infos[k]) if infos is not None else {}))
    return out


def run_interaction(partner: Partner, robot_policy: RobotPolicy, duration_s: float = 10.0,
                    **kwargs) -> Recording:
    """One interaction; see ``run_interactions`` for the keyword arguments."""
    infos = kwargs.pop('infos', None)
    return run_interactions([partner], [robot_policy], duration_s, infos=infos, **kwargs)[0]


def end_pressures(robot: RobotModel, end_points: np.ndarray, seed: int = 0,
                  n_constant: int = 6, first_index: int = 0) -> np.ndarray:
    """End pressures (k, n_muscles) Pa that put ``robot``'s hand at each of the
    ``end_points`` (k, 3) m; for trajectory ``j`` (counted from ``first_index``) the
    ``n_constant`` muscles seeded by ``(seed, j)`` keep their rest pressure (the training
    trajectories' end postures)."""
    n = robot.muscles.n
    out = []
    for j, target in enumerate(np.asarray(end_points, float).reshape(-1, 3), first_index):
        rng = np.random.default_rng([seed, 1000 + j])
        active = np.ones(n, bool)
        active[rng.choice(n, size=min(n_constant, n - 1), replace=False)] = False
        out.append(robot.handshake_pressures(target, active=active))
    return np.asarray(out).reshape(-1, n)


def training_trajectories(sim: Simulator, end_points: np.ndarray = TRAINING_END_POINTS,
                          seed: int = 0, n_constant: int = 6, t_start: float = 1.0,
                          ramp_s: float = 3.0) -> list[OpenLoopPolicy]:
    """Hand-crafted open-loop trajectories: rest -> pressures that put the hand at each end
    point (:func:`end_pressures`), the :func:`bip_ros.io.trajectory_library.ramp` shape."""
    rest = np.asarray(sim.muscles.rest_pa, float)
    return [OpenLoopPolicy(rest.copy(), end, t_start, ramp_s)
            for end in end_pressures(sim.robot, end_points, seed, n_constant)]


def _repetition(params: PartnerParams, rng: np.random.Generator) -> PartnerParams:
    """The same participant on another attempt: pace and reaction redrawn within range."""
    cfg = params.config
    jitter = float(rng.uniform(-0.03, 0.03))
    lo, hi = cfg.reaction_delay_range_s
    return replace(params, speed_factor=float(rng.uniform(*cfg.speed_factor_range)),
                   reaction_delay_s=float(np.clip(params.reaction_delay_s + jitter, lo, hi)),
                   seed=int(rng.integers(2**31)))


def _label(info: dict, interaction: str, labelled: bool) -> dict:
    """``info`` with the ``interaction`` label (bag custom_data) when asked for."""
    return {**info, 'interaction': interaction} if labelled else info


def training_set(seed: int = 0, n_trajectories: int = 12, n_participants: int = 3,
                 n_repetitions: int = 3, progress: bool = False, duration_s: float = 10.0,
                 sim: Simulator | None = None, interaction: str = DEFAULT_INTERACTION,
                 labelled: bool = False) -> list[Recording]:
    """The 12 x 3 x 3 = 108 training demonstrations of ``interaction`` (open-loop robot to
    its end points, human follows); ``labelled`` adds ``interaction`` to every info."""
    sim = sim if sim is not None else Simulator.load(seed)
    ends = interaction_kind(interaction).training_end_points
    if n_trajectories > len(ends):
        raise ValueError(f'at most {len(ends)} training trajectories')
    policies = training_trajectories(sim, ends[:n_trajectories], seed)
    people = make_participants(n_participants, seed)
    partners, pols, infos = [], [], []
    for j, pol in enumerate(policies):
        for person in people:
            for r in range(n_repetitions):
                rng = np.random.default_rng([seed, j, int(person.participant[1:]), r])
                partners.append(Partner(_repetition(person, rng), 'normal', 'follow',
                                        interaction=interaction))
                pols.append(pol)
                infos.append(_label({'kind': 'training', 'participant': person.participant,
                                     'trajectory_id': f'T{j + 1:02d}', 'repetition': str(r + 1),
                                     'speed': 'normal', 'mode': 'follow', 'seed': str(seed)},
                                    interaction, labelled))
    return run_interactions(partners, pols, duration_s, sim=sim, seed=seed, infos=infos,
                            progress=progress)


def static_test_set(seed: int = 0, n_trained: int = 3, n_new: int = 5,
                    speeds: Sequence[str] = SPEEDS, n_repetitions: int = 2,
                    end_points: np.ndarray | None = None, cross: bool = False,
                    progress: bool = False, duration_s: float = 10.0,
                    sim: Simulator | None = None, interaction: str = DEFAULT_INTERACTION,
                    labelled: bool = False) -> list[Recording]:
    """Static test scenarios: open-loop robot to new end points, human follows.

    Participants are the ``n_trained`` training participants plus ``n_new`` new ones.
    Scenario ``k`` pairs end point ``k`` with ``speeds[k]`` (default: 8 x 4 x 2 = 64
    recordings); with ``cross=True`` every end point is run at every speed. ``end_points``
    default to ``interaction``'s static test end points.
    """
    sim = sim if sim is not None else Simulator.load(seed)
    if end_points is None:
        end_points = interaction_kind(interaction).static_test_end_points
    pols = training_trajectories(sim, end_points, seed + 1)
    if cross:
        scen = [(k, s) for k in range(len(pols)) for s in speeds]
    else:
        if len(speeds) != len(pols):
            raise ValueError('pairing needs one speed per end point (or cross=True)')
        scen = list(zip(range(len(pols)), speeds))
    people = make_participants(n_trained + n_new, seed)
    partners, policies, infos = [], [], []
    for person_i, person in enumerate(people):
        for k, speed in scen:
            for r in range(n_repetitions):
                rng = np.random.default_rng([seed, 5000 + k, person_i, r])
                partners.append(Partner(_repetition(person, rng), speed, 'follow',
                                        interaction=interaction))
                policies.append(pols[k])
                infos.append(_label({'kind': 'static_test', 'participant': person.participant,
                                     'trained_participant': str(person_i < n_trained).lower(),
                                     'trajectory_id': f'S{k + 1:02d}', 'repetition': str(r + 1),
                                     'speed': speed, 'mode': 'follow', 'seed': str(seed)},
                                    interaction, labelled))
    return run_interactions(partners, policies, duration_s, sim=sim, seed=seed + 1,
                            infos=infos, progress=progress)


def bip_test_partners(seed: int = 0, n_trained: int = 3, n_new: int = 5,
                      speeds: Sequence[str] = SPEEDS, n_repetitions: int = 2,
                      pause_s: float = 0.0, config: PartnerConfig | None = None,
                      interaction: str = DEFAULT_INTERACTION, prefix: str = 'P',
                      ) -> list[tuple[Partner, dict]]:
    """Leading partners for the closed-loop BIP scenarios, with their ``info``: each picks
    their own end point of ``interaction``; run them with ``run_interactions`` and a BIP
    policy. A non-default interaction is named in the info (``interaction``)."""
    people = make_participants(n_trained + n_new, seed, config, prefix=prefix)
    labelled = interaction != DEFAULT_INTERACTION
    out = []
    for person_i, person in enumerate(people):
        for speed in speeds:
            for r in range(n_repetitions):
                rng = np.random.default_rng([seed, 9000 + SPEEDS.index(speed), person_i, r])
                goal = lead_goal(person.config, rng, interaction)
                out.append((Partner(_repetition(person, rng), speed, 'lead', goal=goal,
                                    pause_s=pause_s, interaction=interaction),
                            _label({'kind': 'bip_test', 'participant': person.participant,
                                    'trained_participant': str(person_i < n_trained).lower(),
                                    'repetition': str(r + 1), 'speed': speed, 'mode': 'lead',
                                    'goal': ' '.join(f'{v:.4f}' for v in goal),
                                    'pause_s': f'{pause_s:g}', 'seed': str(seed)},
                                   interaction, labelled)))
    return out


def static_lead_test_set(seed: int = 0, n_trained: int = 3, n_new: int = 5,
                         speed: str = 'normal', n_repetitions: int = 2,
                         end_points: np.ndarray = STATIC_TEST_END_POINTS,
                         duration_s: float = 10.0, sim: Simulator | None = None,
                         ) -> list[Recording]:
    """The static open-loop trajectories with *leading* partners: the fair counterpart of the
    BIP scenarios, not part of the paper's protocol.

    Every partner is the one ``bip_test_partners`` draws for ``speed`` (same participant, pace,
    reaction delay, own end point and noise seed), run once against each static trajectory:
    the human starts from the go signal exactly as with BIP, so the human's half of any
    BIP-vs-static difference is the same in both conditions (in ``static_test_set`` the human
    follows a robot ramp that only starts at 1 s).
    """
    sim = sim if sim is not None else Simulator.load(seed)
    pols = training_trajectories(sim, end_points, seed + 1)
    pairs = bip_test_partners(seed=seed, n_trained=n_trained, n_new=n_new, speeds=(speed,),
                              n_repetitions=n_repetitions)
    partners, policies, infos = [], [], []
    for proto, info in pairs:
        for k, pol in enumerate(pols):
            partners.append(Partner(proto.params, proto.speed, 'lead', goal=proto.goal))
            policies.append(pol)
            infos.append({**info, 'kind': 'static_test', 'trajectory_id': f'S{k + 1:02d}'})
    return run_interactions(partners, policies, duration_s, sim=sim, seed=seed + 1,
                            infos=infos)

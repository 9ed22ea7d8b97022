"""The BIP-vs-static comparison without the lead the simulated protocol builds in.

In the paper's protocol (``sim.protocol``) the BIP partners lead: they reach from the go
signal after their reaction delay. The static partners follow an open-loop robot ramp that
starts at 1 s, and react only once the robot hand has moved. So the static human starts later
whatever either robot does: part of the TTC advantage (claims 5, 6) and all of "the human
moves earlier with BIP" (claim 8) come from the protocol. Here the static trajectories are run
again with *leading* partners: the same partners as BIP at the static speed (participant,
pace, reaction delay, own end point, noise seed: ``sim.protocol.static_lead_test_set``), and
BIP enters at that speed only. The human then does the same thing in both conditions, and any
difference is the robot's. The TTC, TTC-variance and hand-peak claims are judged again on
these; the other claims do not compare with the static scenarios' timing.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from bip_ros.experiment.claims import (ClaimInputs, ClaimResult, claim_moves_earlier,
                                       claim_ttc_all, claim_ttc_new, claim_ttc_variance)
from bip_ros.experiment.interactions import Interaction, state_on_hand
from bip_ros.experiment.settings import (RATE_HZ, STATIC_SPEED, TTC_THRESHOLD_MPA2,
                                         TTC_WINDOW_S)
from bip_ros.experiment.statistics import hand_profiles, ttc_table

__all__ = ['FAIR_KEYS', 'FAIR_NOTES', 'FAIR_DESIGN', 'FairComparison', 'fair_comparison']

FAIR_DESIGN = ('the static trajectories re-run with leading partners: the very partners of '
               f'BIP ({STATIC_SPEED}) (same participant, pace, reaction delay, own end point '
               'and noise seed) reach from the go signal in both conditions, and only BIP '
               f'({STATIC_SPEED}) enters, so the human side is the same and a difference is '
               'the robot\'s')

_TTC_HUMAN = ('the TTC counts the robot only where its measured pressures reach the threshold '
              '(share of interactions in the text above), otherwise it is the human\'s, and a '
              'leading simulated human ignores the robot: equal TTCs are what the simulation '
              'can give there')

#: what each re-judged claim still has built in once the partners lead in both conditions
FAIR_NOTES = {
    'ttc_new': _TTC_HUMAN,
    'ttc_all': _TTC_HUMAN,
    'ttc_variance': _TTC_HUMAN,
    'moves_earlier': 'yes: a leading simulated human ignores the robot, so with the same '
                     'partners the hands, and their peaks, are identical by construction; the '
                     'simulation cannot test this claim',
}
FAIR_KEYS = tuple(FAIR_NOTES)
_FUNCTIONS = {'ttc_new': claim_ttc_new, 'ttc_all': claim_ttc_all,
              'ttc_variance': claim_ttc_variance, 'moves_earlier': claim_moves_earlier}


@dataclass(frozen=True)
class FairComparison:
    """The re-judged claims, next to the same claims on the paper's protocol."""

    table: dict                       # statistics.ttc_table of BIP + leading-partner static
    hands: dict                       # statistics.hand_profiles: BIP (static speed) vs static
    claims: tuple[ClaimResult, ...]   # FAIR_KEYS order; by_construction = FAIR_NOTES
    original: tuple[ClaimResult, ...]  # the same claims on the paper's protocol
    n_static: int                     # leading-partner static interactions
    #: share of interactions whose measured pressures reach the TTC threshold in some window
    robot_reaches_threshold: dict[str, float]


def fair_comparison(items: list[Interaction], lead_static: list[Interaction],
                    original: list[ClaimResult], prior_velocity: float,
                    rest_pa: np.ndarray) -> FairComparison:
    """Judge ``FAIR_KEYS`` on the BIP interactions of ``items`` against ``lead_static``
    (``Interaction``s with their TTC); ``original`` is every claim on the paper's protocol."""
    bip = [it for it in items if it.kind == 'bip' and it.speed == STATIC_SPEED]
    table = ttc_table(lead_static + bip)
    hands = hand_profiles(lead_static + bip)
    d = ClaimInputs(table, {}, lead_static + bip, {}, hands, prior_velocity,
                    np.asarray(rest_pa, float))
    claims = tuple(replace(_FUNCTIONS[k](d), by_construction=FAIR_NOTES[k]) for k in FAIR_KEYS)
    by_key = {c.key: c for c in original}
    reach = {'BIP': _share_reaching(bip), 'Static': _share_reaching(lead_static)}
    return FairComparison(table, hands, claims, tuple(by_key[k] for k in FAIR_KEYS),
                          len(lead_static), reach)


def _share_reaching(items: list[Interaction]) -> float:
    """Share of ``items`` whose measured pressures (MPa) have a TTC window with a variance at
    or above the robot threshold (NaN when empty)."""
    from bip_ros.core.metrics import sliding_variance
    window = max(int(round(TTC_WINDOW_S * RATE_HZ)), 1)
    hits = [bool(np.any(sliding_variance(state_on_hand(it.rec) / 1e6, window)
                        >= TTC_THRESHOLD_MPA2)) for it in items]
    return float(np.mean(hits)) if hits else float('nan')

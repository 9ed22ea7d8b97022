"""``bench/lag.py --graph``: the control lag of ``bip-ros handshake`` runs, features off / on.

One graph run (``graph.handshake.run_handshake``, sim_partner) per speed and setting: bip_node
``feasible_trajectory`` and smoother ``compensate_lag`` both off, then both on. The numbers
are :func:`bip_ros.graph.analysis.lag_summary`'s (first interaction), as markdown rows.
"""
from __future__ import annotations

import contextlib
import io
import json
import tempfile
from pathlib import Path

__all__ = ['graph_lag_rows']


def graph_lag_rows(speeds=('fast', 'normal', 'slow'), duration_s: float = 14.0,
                   out: Path | None = None, baseline: bool = False) -> list[str]:
    """Markdown rows: setting, speed, lag, RMSE, outside / samples, final phase. With
    ``baseline`` the 'off' runs also use the paper's 3 Hz re-plans and smoother alpha/beta
    0.5/0.1 (the graph's defaults before issue 13)."""
    from bip_ros.graph.handshake import RunOptions, run_handshake
    base = Path(out) if out is not None else Path(tempfile.mkdtemp(prefix='bip_lag_'))
    rows = ['| graph | speed | lag (moving muscles, median) | RMSE pred vs meas | outside '
            'reachable set | final phase |', '|---|---|---|---|---|---|']
    for on in (False, True):
        for speed in speeds:
            d = base / f'{speed}_{"on" if on else "off"}'
            paper = baseline and not on
            rate = {'publish_rate_hz': 3.0} if paper else {}
            ab = {'alpha': 0.5, 'beta': 0.1} if paper else {}
            opts = RunOptions(duration_s=duration_s, speed=speed,
                              bip_params={'feasible_trajectory': on},
                              smoother_params={'compensate_lag': on, 'tick_on_trajectory': on,
                                               **ab}, **rate)
            with contextlib.redirect_stdout(io.StringIO()):
                run_handshake(opts, d)
            s = json.loads((d / 'summary.json').read_text())
            lag = s.get('lag_moving_s', float('nan'))
            label = ('off (3 Hz, alpha/beta 0.5/0.1)' if paper else
                     f'{"on" if on else "off"} ({opts.publish_rate_hz:g} Hz)')
            rows.append(f'| {label} | {speed} | {lag * 1e3:.0f} ms | '
                        f'{s.get("lag_rmse_pa", float("nan")) / 1e3:.1f} kPa | '
                        f'{s.get("lag_outside", 0)} / {s.get("lag_samples", 0)} | '
                        f'{s.get("final_phase", float("nan")):.3f} |')
    return rows

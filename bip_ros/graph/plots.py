"""The figures of a graph run (matplotlib, Agg): the hand, the phase with its active spans, and
the measured vs predicted vs reference pressures of the four muscles that move most."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from bip_ros.graph.analysis import MonitorStreams, active_spans, predicted_at

__all__ = ['plot', 'plot_from_summary_monitor']


def plot(mon: MonitorStreams, out: Path) -> list[Path]:
    """Write ``hand.png``, ``phase.png`` and ``pressures.png`` (those with data) into ``out``."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    out.mkdir(parents=True, exist_ok=True)
    files = []
    with mon.lock:
        t0 = min([x[0] for x in (mon.hand.rx, mon.state.rx) if x] or [0.0])
        if mon.hand.v:
            h = np.asarray(mon.hand.v)
            fig, ax = plt.subplots(figsize=(8, 4))
            for j, lab in enumerate('xyz'):
                ax.plot(np.asarray(mon.hand.t) - t0, h[:, j], label=lab)
            ax.set(xlabel='t (s)', ylabel='hand position (m)', title='/human/right_hand')
            ax.legend()
            files.append(out / 'hand.png')
            fig.savefig(files[-1], dpi=90)
            plt.close(fig)
        if mon.phase.v:
            p = np.asarray(mon.phase.v)
            fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
            tt = np.asarray(mon.phase.rx) - t0
            a1.plot(tt, p[:, 0])
            a1.fill_between(tt, p[:, 0] - p[:, 2], p[:, 0] + p[:, 2], alpha=0.3)
            a1.set(ylabel='phase')
            a2.plot(tt, p[:, 1])
            a2.set(xlabel='t (s)', ylabel='phase velocity (1/s)')
            for a, b in active_spans(mon, tt[-1] + t0):
                a1.axvspan(a - t0, b - t0, color='g', alpha=0.08)
            files.append(out / 'phase.png')
            fig.savefig(files[-1], dpi=90)
            plt.close(fig)
        if mon.state.v and mon.names:
            st_t, st = np.asarray(mon.state.t), np.vstack(mon.state.v)
            pred = predicted_at(mon, st_t)
            rf_t = np.asarray(mon.reference.t)
            rf = np.vstack(mon.reference.v) if mon.reference.v else None
            span = np.nan_to_num(np.nanmax(pred, 0) - np.nanmin(pred, 0)) if \
                np.isfinite(pred).any() else np.ptp(st, 0)
            pick = np.argsort(span)[::-1][:4]
            fig, axes = plt.subplots(len(pick), 1, figsize=(8, 2.2 * len(pick)), sharex=True)
            for ax, j in zip(np.atleast_1d(axes), pick):
                ax.plot(st_t - t0, st[:, j] / 1e3, label='measured')
                ax.plot(st_t - t0, pred[:, j] / 1e3, label='predicted (/bip/trajectory)')
                if rf is not None:
                    ax.step(rf_t - t0, rf[:, j] / 1e3, where='post', label='reference')
                ax.set(ylabel='kPa', title=mon.names[j])
            np.atleast_1d(axes)[0].legend(fontsize=7)
            np.atleast_1d(axes)[-1].set(xlabel='t (s)')
            fig.tight_layout()
            files.append(out / 'pressures.png')
            fig.savefig(files[-1], dpi=90)
            plt.close(fig)
    return files


def plot_from_summary_monitor(mon: MonitorStreams, out: Path) -> list[Path]:
    """:func:`plot`, but a failure is a warning on stderr (no files), never hides the summary."""
    try:
        return plot(mon, out)
    except Exception as exc:  # noqa: BLE001 - plots must not hide the summary
        print(f'bip-ros: warning: plotting failed: {exc}', file=sys.stderr)
        return []

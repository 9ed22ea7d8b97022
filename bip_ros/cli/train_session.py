"""``bip-ros train SESSION_DIR``: train on a collection session (a folder with
``manifest.json``, :mod:`bip_ros.io.session`).

Only demonstrations that passed their checks are used; the others are listed with the reason
(their status and first problem). Participant ids come from the manifest (they drive the
leave-one-participant-out noise choice of :func:`bip_ros.core.tuning.train_tuned`). The report
gives, per participant, the cross-validated controlled-DoF error of the chosen noise on that
participant's demonstrations by a model trained without them; the figure
``<model stem>_demonstrations.png`` beside the model shows every used demonstration per DoF.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ['session_inputs', 'per_participant_error', 'plot_demonstrations', 'train_on_session']


def session_inputs(root, rate_hz: float, controlled_topic: str):
    """``(used Demonstrations, rejected [(demo id, reason)])`` of the session in ``root``."""
    from bip_ros.io.bags import BagError
    from bip_ros.io.demonstrations import InputError, load_inputs
    from bip_ros.io.session import Session
    session = Session.open(root)
    used, rejected = [], []
    for d in session.demos:
        if d.status != 'passed':
            why = d.checks[0] if d.checks else (d.note or 'no bag')
            rejected.append((d.id, f'{d.status}: {why}'))
            continue
        try:
            demo = load_inputs([str(session.bag_path(d))], None, rate_hz, controlled_topic)[0]
        except (BagError, InputError) as exc:
            rejected.append((d.id, f'unreadable: {exc}'))
            continue
        demo.info = {**demo.info, 'participant': d.participant,
                     'trajectory_id': d.trajectory_id, 'session_id': d.id}
        used.append(demo)
    return used, rejected


def per_participant_error(demos, model, train_kwargs: dict) -> dict[str, float]:
    """Per participant: the chosen noise's controlled-DoF error (scaled MSE at 25/50/75/100 %,
    the tuning criterion) on their demonstrations, by a model trained on the others. Empty
    with fewer than 2 participants."""
    from bip_ros.core.model import BipModel
    from bip_ros.core.tuning import Candidate, cross_validate, observed_groups
    parts = [d.info['participant'] for d in demos]
    if len(set(parts)) < 2:
        return {}
    chosen = model.noise_tuning.get('chosen', {})
    groups = observed_groups(model.units, model.observed_idx)
    out = {}
    for p in sorted(set(parts)):
        keep = [d.data for d, q in zip(demos, parts) if q != p]
        held = [d.data for d, q in zip(demos, parts) if q == p]
        m = BipModel.train(keep, model.observed_idx, noise_inflation=1.0, **train_kwargs)
        cand = Candidate(dict(chosen.get('scales', {g: 1.0 for g in groups})),
                         float(chosen.get('phase_accel_noise', model.phase_accel_noise)))
        cross_validate([(m, m.noise_var.copy(), held)], groups, [cand])
        out[p] = cand.ctl
    return out


def plot_demonstrations(demos, path: Path, max_dofs: int = 30) -> Path:
    """One panel per DoF (hand m, pressures kPa) against normalised time, a line per
    demonstration coloured by participant."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    names = demos[0].dof_names[:max_dofs]
    cols = 5
    rows = int(np.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.2 * rows), squeeze=False)
    parts = sorted({d.info.get('participant', '?') for d in demos})
    colours = {p: plt.cm.tab10(k % 10) for k, p in enumerate(parts)}
    for j, name in enumerate(names):
        ax = axes[j // cols][j % cols]
        for d in demos:
            x = np.linspace(0.0, 1.0, len(d.data))
            y = d.data[:, j] * (1e-3 if d.units[j] == 'Pa' else 1.0)
            ax.plot(x, y, lw=0.8, color=colours[d.info.get('participant', '?')])
        ax.set_title(f'{name} [{"kPa" if demos[0].units[j] == "Pa" else demos[0].units[j]}]',
                     fontsize=8)
        ax.tick_params(labelsize=6)
    for j in range(len(names), rows * cols):
        axes[j // cols][j % cols].axis('off')
    fig.suptitle(f'{len(demos)} demonstrations per DoF (colour: participant '
                 f'{", ".join(parts)}), time normalised', fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def train_on_session(args, out: Path, say) -> int:
    """Train ``args.inputs[0]`` (a session folder) into ``out``; print the report with
    ``say``. Returns 0."""
    from bip_ros.cli.errors import CliError
    from bip_ros.io.demonstrations import train_model
    root = Path(args.inputs[0])
    used, rejected = session_inputs(root, args.rate_hz, args.controlled_topic)
    if len(used) < 2:
        raise CliError(f'{root}: {len(used)} demonstration(s) passed; training needs at least 2')
    quiet = args.quiet
    model = train_model(used, n_basis=args.n_basis, width=args.width, scale=not args.no_scale,
                        shrinkage=args.shrinkage, noise_inflation=args.noise_inflation,
                        phase_accel_noise=args.phase_accel_noise, show_progress=not quiet,
                        log=None if quiet else say)
    model.info.update({'filter': args.filter, 'session': str(root.resolve()),
                       'participants': sorted({d.info['participant'] for d in used})})
    model.save(out)
    kwargs = dict(dof_names=used[0].dof_names, units=used[0].units,
                  sample_rate_hz=used[0].rate_hz, n_basis=args.n_basis, width=args.width,
                  scale=not args.no_scale, shrinkage=args.shrinkage)
    errors = per_participant_error(used, model, kwargs)
    figure = plot_demonstrations(used, out.parent / f'{out.stem}_demonstrations.png')
    say(f'session {root}: {len(used)} demonstration(s) used, {len(rejected)} rejected')
    for demo_id, why in rejected:
        say(f'  rejected {demo_id}: {why}')
    by_p: dict[str, int] = {}
    for d in used:
        by_p[d.info['participant']] = by_p.get(d.info['participant'], 0) + 1
    chosen = model.noise_tuning.get('chosen', {})
    say(f'noise chosen by {model.noise_tuning.get("folds", "cross-validation")}: '
        f'controlled-DoF error {chosen.get("ctl", float("nan")):.4f} (scaled MSE)')
    for p, n in sorted(by_p.items()):
        err = errors.get(p)
        shown = f'{err:.4f}' if err is not None else 'n/a (one participant: k-fold above)'
        say(f'  participant {p}: {n} demonstration(s), held-out controlled-DoF error {shown}')
    say(f'model: {model.n_demos} demonstrations, {model.n_dof} DoFs -> {out}; figure: {figure}')
    return 0

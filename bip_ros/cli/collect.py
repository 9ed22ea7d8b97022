"""``bip-ros collect SESSION_DIR``: a demonstration-collection session against the collection
graph (robot or simulation).

A new SESSION_DIR needs ``--participants`` and ``--library``; an existing one (it holds
``manifest.json``) is resumed where it stopped, the interrupted attempt's bag moved aside
(:mod:`bip_ros.io.session`). ``--sim`` starts the simulated collection graph itself (sim_plant,
pam_driver, sim_partner following the robot, recorder into SESSION_DIR/bags, trajectory_player);
without it, ``bip-ros collect`` attaches to a running graph on ``$ROS_DOMAIN_ID`` (its recorder
must write into SESSION_DIR/bags: ``out_dir:=SESSION_DIR/bags``). The loop itself is
:mod:`bip_ros.cli.collect_loop`. Exit 0: session complete; 3: stopped early (quit, e-stop or
driver fault: resume with the same command); 2: a bad argument, library or session folder.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from bip_ros.cli.errors import CliError

__all__ = ['add_parser', 'cmd_collect']


def add_parser(sub) -> None:
    p = sub.add_parser('collect', help='record a demonstration session (operator prompts, '
                       'checks, resume)',
                       description='Record demonstrations: participant x trajectory x '
                                   'repetition in a seeded order, each bag checked; an '
                                   'interrupted session resumes where it stopped.')
    p.add_argument('session', metavar='SESSION_DIR', help='session folder (new or to resume)')
    p.add_argument('--participants', default=None, metavar='P01,P02',
                   help='participant ids, comma-separated (new session)')
    p.add_argument('--library', default=None, help='trajectory library YAML (new session)')
    p.add_argument('--trajectories', default=None, metavar='T01,T02',
                   help='only these trajectory ids of the library (default: all)')
    p.add_argument('--repetitions', type=int, default=1, help='repetitions per trajectory')
    p.add_argument('--seed', type=int, default=0, help='seed of the randomised order')
    p.add_argument('--sim', action='store_true', help='start the simulated collection graph '
                   '(default: attach to a running graph on $ROS_DOMAIN_ID)')
    p.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID of the graph')
    p.add_argument('--headless', action='store_true', help='no prompts (tests, scripted runs)')
    p.add_argument('--countdown', type=int, default=3, help='seconds counted down before play')
    p.add_argument('--retries', type=int, default=1,
                   help='headless: re-record a bag that fails its checks this many times')
    p.add_argument('--expect-rate', action='append', default=[], metavar='TOPIC=HZ',
                   help='expected rate of a recorded topic (as bags check)')
    p.add_argument('--timeout-margin', type=float, default=30.0, metavar='S',
                   help='abort a demonstration this long after its trajectory should end')
    p.set_defaults(func=cmd_collect)


def _ids(text: str | None, what: str) -> list[str]:
    items = [s.strip() for s in (text or '').split(',') if s.strip()]
    if text is not None and not items:
        raise CliError(f'--{what}: give at least one id')
    return items


def _library(path: Path):
    from bip_ros.io.trajectory_library import load_library
    from bip_ros.params import MuscleSet
    return load_library(path, MuscleSet.load())


def open_or_create(args):
    """The session of ``args.session`` (to resume, or new) and its library, with a line to say
    which."""
    from bip_ros import paths
    from bip_ros.io.session import Session, is_session
    root = Path(args.session)
    if is_session(root):
        session = Session.open(root)
        lib = _library(session.library_path) if session.library_path else None
        return session, lib, [f'resuming {root}']
    if not args.participants or not args.library:
        raise CliError(f'{root}: a new session needs --participants and --library')
    participants = _ids(args.participants, 'participants')
    lib = _library(Path(args.library))          # one line on a bad library, nothing created
    chosen = _ids(args.trajectories, 'trajectories') or lib.ids
    for t in chosen:
        lib.get(t)
    config = [p for p in (paths.config_path(n) for n in
                          ('muscles', 'pam_driver', 'recorder', 'trajectory_player',
                           'sim_partner', 'plant')) if p.is_file()]
    session = Session.create(root, participants, chosen, args.repetitions, args.seed,
                             Path(args.library), config)
    return session, lib, [f'new session {root}: {len(session.demos)} demonstrations']


def _check_args(args) -> None:
    if args.repetitions < 1:
        raise CliError(f'--repetitions must be >= 1, got {args.repetitions}')
    if args.countdown < 0 or args.retries < 0:
        raise CliError('--countdown and --retries must be >= 0')
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise CliError(f'--domain-id must lie in 0..232, got {args.domain_id}')


def cmd_collect(args) -> int:
    _check_args(args)
    from bip_ros.cli.collect_loop import Ui, run_session
    from bip_ros.io.bags.check import CheckRules, parse_rate
    try:
        rates = dict(parse_rate(t) for t in args.expect_rate)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    session, lib, notes = open_or_create(args)
    ui = Ui(args.headless, args.countdown, args.retries)
    for line in notes:
        ui.say(line)
    durations = {t.id: t.duration_s for t in lib.trajectories} if lib is not None else {}
    graph, link = _connect(args, session)
    try:
        link.stop_recording()            # a recorder left running by a killed session ...
        for line in session.resume():    # ... before its bag is moved aside
            ui.say(line)
        return run_session(session, link, ui, CheckRules().with_rates(rates), durations,
                           args.timeout_margin, progress=not args.headless)
    except KeyboardInterrupt:
        link.cancel()
        link.stop_recording()
        ui.say('interrupted: robot gliding to rest; resume with the same command')
        return 130
    finally:
        link.close()
        if graph is not None:
            graph.stop()


def _connect(args, session):
    """``(graph or None, link)``: the simulated collection graph started here, or a link to
    the running one."""
    from bip_ros.graph.collect_link import GraphLink, start_collection_graph, stop_leftover_graph
    if args.sim:
        if session.library_path is None:
            raise CliError(f'{session.root}: the session has no library to play')
        n = stop_leftover_graph(session.root / 'logs')
        if n:
            print(f'stopped {n} node process(es) a killed session left running', flush=True)
        print(f'starting the simulated collection graph (logs in {session.root / "logs"}) ...',
              file=sys.stderr, flush=True)
        return start_collection_graph(session.bags_dir, session.library_path, args.domain_id,
                                      session.root / 'logs')
    domain = args.domain_id if args.domain_id is not None else \
        int(os.environ.get('ROS_DOMAIN_ID', '0') or 0)
    link = GraphLink(domain)
    if not link.wait_ready(20.0):
        link.close()
        raise CliError(f'no collection graph on ROS_DOMAIN_ID={domain} (driver state ok, '
                       'recorder and trajectory_player services)')
    return None, link

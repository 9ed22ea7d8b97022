"""The paper's handshake experiment (§IV) re-run in simulation: ``bip-ros report``.

Pipeline (ROS-free; with ``--graph`` the BIP interactions run through the node graph, see
``graph_runner`` and ``bip_ros.graph.report_graph``):

1. ``run``: train a model on the simulated training set (``protocol.training_set``: 12
   open-loop trajectories x 3 participants x 3 repetitions = 108 demonstrations; hand x/y/z
   observed, the 27 measured muscle pressures controlled);
2. ``run``: test the 3 training participants + 5 new ones, each 2 repetitions of
   - BIP (closed loop, ``sim.closed_loop.BipPolicy``) at speeds fast / normal / slow / none,
   - 4 static open-loop trajectories to new end points (the human follows at normal speed),
   = 128 interactions, plus one normal-speed BIP interaction per participant with an
   artificial pause at the start (the paper's pause case, not part of the 128);
3. ``statistics`` / ``correlations``: Time-to-Completion table (Table I), phase statistics,
   correlations; ``claims``: one function per paper claim, each a typed ``ClaimResult``;
4. ``figures`` and ``markdown`` (with ``evidence``): PNG figures and ``report.md``;
   ``report.build_report`` ties it together and writes ``report.json``.

``--quick`` (``settings.QUICK``) shrinks every set (12 demonstrations, 1 trained + 1 new
participant, one repetition) so the whole report runs in seconds; the numbers are then only a
smoke test. ``--graph`` runs the BIP and pause interactions (the same partners, speeds, goals
and pauses) one after the other through one running node graph (about 12 s each: 10 quick
ones take ~2.5 min, the 72 full ones ~15 min); the static open-loop scenarios involve no BIP
and stay on the core simulator.

Nothing in this package imports rclpy.
"""

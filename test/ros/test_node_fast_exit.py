"""The fast exit of a node process (``bip_ros.ros.fast_exit``): only for a node that runs as
its own process, never in-process; a recorder ended by SIGINT leaves a closed, readable bag
and its ``~/.ros/log`` file keeps the last line ("closed ..."); exit code 0 either way."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bip_ros.ros import fast_exit

ROOT = Path(__file__).resolve().parents[2]


def test_enabled_unless_turned_off():
    assert fast_exit.enabled({})
    assert fast_exit.enabled({'BIP_ROS_FAST_EXIT': '1'})
    for off in ('0', 'false', 'No', ' off '):
        assert not fast_exit.enabled({'BIP_ROS_FAST_EXIT': off})


def test_a_test_function_is_not_its_own_process():
    """Called from here (a function under pytest), run() must return: maybe_exit gives the
    code back instead of ending pytest."""
    frame = sys._getframe()
    assert not fast_exit.own_process(frame, args_given=False)
    assert not fast_exit.own_process(frame, args_given=True)
    assert fast_exit.maybe_exit(3, frame, False) == 3


def test_the_top_of_main_is_its_own_process():
    """A ``__main__`` module calling main() at its top level (console script, python -m):
    own process; with an argument list it is not."""
    code = compile('import sys\ndef main():\n    return sys._getframe()\nf = main()\n',
                   '<script>', 'exec')
    env = {'__name__': '__main__'}
    exec(code, env)
    assert fast_exit.own_process(env['f'], args_given=False)
    assert not fast_exit.own_process(env['f'], args_given=True)
    env = {'__name__': 'some_module'}
    exec(code, env)
    assert not fast_exit.own_process(env['f'], args_given=False)


def _recorder(tmp_path: Path, fast: bool) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT), ROS_LOG_DIR=str(tmp_path / 'log'),
               BIP_ROS_FAST_EXIT='1' if fast else '0', PYTHONUNBUFFERED='1')
    return subprocess.Popen(
        [sys.executable, '-m', 'bip_ros.ros.nodes.recorder', '--ros-args',
         '-p', f'out_dir:={tmp_path}', '-p', 'topics:=["pam/state"]'],
        env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


@pytest.mark.parametrize('fast', [True, False])
def test_recorder_sigint_closes_a_readable_bag_and_keeps_the_log(make_rig, tmp_path, fast):
    from rosbags.rosbag2 import Reader
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from bip_ros.io.bags import read_streams
    from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp
    from bip_ros.ros.qos import SENSOR_QOS

    rig = make_rig()
    pub = rig.node.create_publisher(JointState, 'pam/state', SENSOR_QOS)
    client = rig.node.create_client(Trigger, 'recorder/start')
    proc = _recorder(tmp_path, fast)
    try:
        assert rig.spin(90.0, until=client.service_is_ready), 'recorder/start never came up'
        future = client.call_async(Trigger.Request())
        assert rig.spin(30.0, until=future.done) and future.result().success, future.result()
        names = [f'm{i}' for i in range(27)]
        sent = 0
        t_end = time.monotonic() + 2.0
        while time.monotonic() < t_end:
            pub.publish(joint_state(names, np.full(27, 0.1), sec_to_stamp(now_sec(rig.node))))
            sent += 1
            rig.spin(0.01)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out[-3000:]
    assert 'Traceback' not in out, out[-3000:]
    bag = tmp_path / 'demo_001'
    with Reader(bag) as reader:         # opens as it is: no recovery needed
        n_read = sum(1 for _ in reader.messages())
    state = read_streams(bag, ['/pam/state'])['/pam/state']
    print(f'\nfast={fast}: {sent} published, {n_read} in the bag')
    assert 0 < n_read <= sent and len(state.t) == n_read
    logs = list((tmp_path / 'log').glob('*.log'))
    assert len(logs) == 1, logs
    last = logs[0].read_text().strip().splitlines()[-1]
    assert f'closed {bag} ({n_read} messages)' in last, last
    assert f'closed {bag}' in out, out[-3000:]


@pytest.mark.parametrize('module,args', [('smoother', ()), ('sim_plant', ()),
                                         ('pam_driver', ('-p', 'backend:=internal')),
                                         ('bip_node', ())])
def test_fast_exit_leaves_no_fast_dds_segments(module, args):
    """The rcl context is destroyed before ``os._exit``: the participant's shared-memory
    segments go with it (without that, each node left 8 files in /dev/shm)."""
    sys.path.insert(0, str(ROOT / 'test' / 'tools'))
    try:
        import tools_env as te
    finally:
        sys.path.pop(0)
    domain = int(os.environ['ROS_DOMAIN_ID'])
    before = te.shm_files()
    env = dict(os.environ, PYTHONPATH=str(ROOT), BIP_ROS_FAST_EXIT='1')
    proc = subprocess.Popen([sys.executable, '-m', f'bip_ros.ros.nodes.{module}', '--ros-args',
                             *args],
                            env=env, cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(8.0)
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out[-3000:]
    orphans = te.orphan_segments(before, domain)
    assert not orphans, orphans

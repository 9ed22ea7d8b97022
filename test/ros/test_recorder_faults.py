"""Recorder faults (issue 10 item 6): a write error (ENOSPC) closes the bag with what it has
(metadata written, readable), reports ERROR and refuses a new bag until space is back; gaps
longer than 3 periods are counted in the bag's custom_data and in diagnostics."""
from __future__ import annotations

import collections
import errno
import time

import numpy as np
import pytest
from rosbags.rosbag2 import Reader

from node_harness import NodeRig, spin
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from bip_ros.io.bags import ChunkedBagWriter
from bip_ros.io.bags.raw import read_metadata_yaml
from bip_ros.ros.convert import joint_state, now_sec, sec_to_stamp
from bip_ros.ros.diagnostics import Diagnostics
from bip_ros.ros.nodes import recorder as recorder_mod
from bip_ros.ros.nodes.recorder import Recorder
from bip_ros.ros.qos import SENSOR_QOS

Usage = collections.namedtuple('Usage', 'total used free')


@pytest.fixture(scope='module', autouse=True)
def ros(ros_context):
    yield


class Rig(NodeRig):
    def __init__(self, out_dir):
        super().__init__(name='recorder_fault_test')
        self.pub = self.node.create_publisher(JointState, '/pam/state', SENSOR_QOS)
        self.rec = self.add(Recorder(parameter_overrides=[
            Parameter('out_dir', value=str(out_dir)), Parameter('topics', value=['/pam/state']),
            Parameter('min_free_bytes', value=1000)]))
        spin(self.ex, 0.3)

    def stream(self, seconds, period=0.01):
        end, nxt = time.monotonic() + seconds, 0.0
        while time.monotonic() < end:
            if time.monotonic() >= nxt:
                self.pub.publish(joint_state(['a', 'b'], np.ones(2),
                                             sec_to_stamp(now_sec(self.node))))
                nxt = time.monotonic() + period
            self.ex.spin_once(timeout_sec=0.002)

    def start(self):
        return self.rec._srv_start(Trigger.Request(), Trigger.Response())


def test_disk_full_closes_the_bag_reports_error_and_refuses_until_space_is_back(
        tmp_path, monkeypatch):
    rig = Rig(tmp_path / 'rec')
    rec = rig.rec
    try:
        assert rig.start().success
        rig.stream(0.5)
        before = rec.messages
        assert before > 10
        bag = rec.current

        def full(self, *args, **kwargs):
            raise OSError(errno.ENOSPC, 'No space left on device')

        monkeypatch.setattr(ChunkedBagWriter, 'write', full)
        monkeypatch.setattr(recorder_mod.shutil, 'disk_usage', lambda p: Usage(10**9, 10**9, 0))
        rig.stream(0.3)                                   # no crash: the callback returned
        assert rec.writer is None and 'No space left' in rec.write_error
        level, text, _ = rec._diag()
        assert level == Diagnostics.ERROR and 'write error' in text
        assert (bag / 'metadata.yaml').is_file()
        with Reader(bag) as reader:
            assert sum(1 for _ in reader.messages()) == before
        res = rig.start()
        print(f'\nstart while full: {res.message}')
        assert not res.success and 'free' in res.message
        monkeypatch.undo()                                 # space is back
        res = rig.start()
        assert res.success, res.message
        assert rec.write_error == '' and rec._diag()[0] == Diagnostics.OK
        rec._srv_stop(Trigger.Request(), Trigger.Response())
    finally:
        rig.close()


def test_gaps_are_counted_in_custom_data_and_diagnostics(tmp_path):
    rig = Rig(tmp_path / 'rec')
    rec = rig.rec
    try:
        assert rig.start().success
        bag = rec.current
        rig.stream(0.6, period=0.02)
        time.sleep(0.5)                                    # the recorder stalls
        rig.stream(0.4, period=0.02)
        level, text, vals = rec._diag()
        print(f'\ndiagnostics: {text}; {vals["gaps /pam/state"]}')
        assert level == Diagnostics.WARN and 'gap' in text
        assert rec._srv_stop(Trigger.Request(), Trigger.Response()).success
        custom = read_metadata_yaml(bag)['custom_data']
        print(f'custom_data: {custom}')
        assert int(custom['bip_ros.gaps']) >= 1
        assert custom['bip_ros.gaps./pam/state'].startswith(custom['bip_ros.gaps'])
    finally:
        rig.close()

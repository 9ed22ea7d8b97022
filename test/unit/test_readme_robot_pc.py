"""The README's robot-PC section (issue 16) says what a ROS 2 user needs and says it right:
the pip route to ``ros2 run`` / ``ros2 launch`` (``bip-ros ros2-setup`` + ``AMENT_PREFIX_PATH``,
both real), the robot launch file (shipped), and the two-host settings (domain id, discovery
range, the UDP port range of its example domain as Fast DDS computes it, multicast group)."""
from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def _section(title_start: str) -> str:
    text = (REPO / 'README.md').read_text()
    m = re.search(rf'^## {re.escape(title_start)}.*?(?=^## )', text, re.S | re.M)
    assert m, f'README has no section starting "## {title_start}"'
    return m.group(0)


def test_pip_route_names_a_real_command_and_the_ament_prefix():
    from bip_ros.cli.main import build_parser

    sec = _section('On a robot PC')
    assert 'bip-ros ros2-setup' in sec and 'AMENT_PREFIX_PATH' in sec
    # the command the README gives exists
    args = build_parser().parse_args(['ros2-setup', '--prefix', '/tmp/x'])
    assert callable(getattr(args, 'func', None))


def test_robot_launch_file_is_shipped():
    sec = _section('On a robot PC')
    assert 'robot.launch.py' in sec
    assert (REPO / 'launch_scripts' / 'robot.launch.py').is_file()


def test_two_host_settings_and_port_range():
    sec = _section('On a robot PC')
    two = sec[sec.index('**Two hosts**'):]
    for needle in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET', '239.255.0.1',
                   'ROS_STATIC_PEERS'):
        assert needle in two, needle
    m = re.search(r'domain (\d+): (\d+)-(\d+)', two)
    assert m, 'the example port range is missing'
    d, lo, hi = (int(g) for g in m.groups())
    # RTPS well-known ports: PB 7400, DG 250; participants use offsets up to DG - 1
    assert (lo, hi) == (7400 + 250 * d, 7400 + 250 * d + 249)
    assert '+10 + 2*i' in two and '+11 + 2*i' in two     # d1 = 10, d3 = 11, PG = 2

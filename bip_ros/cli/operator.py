"""``bip-ros operator``: operator actions on the robot PC (docs/SAFETY.md, "Operator actions").

``unlock`` writes an operator token (0600, a 0700 directory of this user; valid
``TOKEN_MAX_AGE_S`` s) that lets the driver accept changes of its safety parameters (then
``ros2 param set /pam_driver ramp_time_s 2.0``); ``lock`` removes it; ``reset-estop`` writes
a token and calls ``/pam_driver/reset_estop``, which consumes it. Run them as the account
that runs pam_driver, on the robot PC: a process elsewhere on the ROS domain cannot.
"""
from __future__ import annotations

from bip_ros.cli.errors import CliError

__all__ = ['add_parser', 'cmd_operator']


def add_parser(sub) -> None:
    p = sub.add_parser('operator', help='operator actions: reset the e-stop, unlock safety '
                                        'parameters (on the robot PC)',
                       description='Operator actions that a process on the ROS domain cannot '
                                   'take alone (docs/SAFETY.md).')
    p.add_argument('action', choices=('reset-estop', 'unlock', 'lock'))
    p.add_argument('--token-path', default='', help="the driver's operator_token_path "
                   "(default $XDG_RUNTIME_DIR/bip_ros/operator_token)")
    p.add_argument('--node', default='/pam_driver', help='the driver node (default /pam_driver)')
    p.add_argument('--timeout', type=float, default=5.0, help='service wait, s')
    p.set_defaults(func=cmd_operator)


def cmd_operator(args) -> int:
    from bip_ros.control.operator import TOKEN_MAX_AGE_S, remove_token, token_path, write_token

    path = token_path(args.token_path)
    if args.action == 'lock':
        print(f'operator token {"removed" if remove_token(path) else "not present"}: {path}')
        return 0
    try:
        write_token(path)
    except OSError as exc:
        raise CliError(f'cannot write the operator token {path}: {exc}') from None
    if args.action == 'unlock':
        print(f'operator token written to {path}: safety parameters of {args.node} can be '
              f'changed for {TOKEN_MAX_AGE_S:g} s (`bip-ros operator lock` ends it)')
        return 0
    from bip_ros.ros.operator import call_trigger
    service = args.node.rstrip('/') + '/reset_estop'
    try:
        ok, message = call_trigger(service, args.timeout)
    except TimeoutError as exc:
        remove_token(path)
        raise CliError(str(exc)) from None
    if not ok:
        remove_token(path)
        raise CliError(f'{service}: {message}')
    print(f'{service}: {message}')
    return 0

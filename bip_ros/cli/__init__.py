"""The ``bip-ros`` command line: ``main`` (argparse, dispatch, errors) and one module per
subcommand. Commands call library functions; the library never imports this package."""
from bip_ros.cli.errors import CliError
from bip_ros.cli.main import main

__all__ = ['CliError', 'main']

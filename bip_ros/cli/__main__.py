"""``python -m bip_ros.cli``: the same as the ``bip-ros`` console script."""
import sys

from bip_ros.cli.main import main

sys.exit(main())

"""``python -m sim_bridge.cli``: the ``coopsearch`` command."""

import sys

from .main import main

sys.exit(main())

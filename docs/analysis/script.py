"""How every analysis here starts: a bad ``--runs``, ``--seed`` or strategy is one line
on stderr and status 2, not a traceback."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable

from mission_ctrl.config import ConfigError


def run(main: Callable[[], None], file: str) -> None:
    """Run an analysis's ``main``; ``file`` is its ``__file__``, which names it in errors."""
    try:
        main()
    except ConfigError as e:
        print(f"{Path(file).name}: error: {e}", file=sys.stderr)
        sys.exit(2)

"""``coopsearch``, the one command for users: a thin layer over :mod:`sim_bridge.api`.

- :mod:`.main`: the commands, and :func:`main`;
- :mod:`.parser`: every command's options; :mod:`.help` how their defaults are shown;
- :mod:`.mavlink`: the options that act on the MAVLink transport;
- :mod:`.onboard`: ``coopsearch onboard``, one vehicle's companion planner.
"""

from .main import build_parser, main

__all__ = ["build_parser", "main"]

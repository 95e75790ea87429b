"""Where :class:`LoopOptions` was first documented (``sim_bridge.closed_loop.LoopOptions``);
the runners live in :mod:`sim_bridge.runs`."""

from .runs.options import LoopOptions

__all__ = ["LoopOptions"]

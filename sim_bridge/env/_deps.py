"""The optional packages the environments stand on, checked once with a one-line hint."""

from __future__ import annotations

INSTALL_HINT = "pip install 'coopsearch[env]'"


def require() -> None:
    """Raise ImportError naming the install command if PettingZoo or Gymnasium is missing:
    only ``sim_bridge.env`` needs them, the rest of the project runs without."""
    missing = []
    for name in ("pettingzoo", "gymnasium"):
        try:
            __import__(name)
        except ImportError:
            missing.append(name)
    if missing:
        raise ImportError(f"sim_bridge.env needs {' and '.join(missing)}: {INSTALL_HINT}")

"""Pictures of an episode for people: the team's maps and where the UAVs are.

Drawn from the fused map (every observation made so far) and the threat map, north up;
like the observations, they show beliefs, never where the targets are.
"""

from __future__ import annotations

import numpy as np

from .core import SearchCore

CELL_PIXELS = 8
UAV_COLOUR = np.array([40, 90, 230], dtype=np.float64)
CONFIRMED_COLOUR = np.array([30, 170, 60], dtype=np.float64)


def _team(core: SearchCore, episode: int
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Certainty, confirmed, threat as ``(Ly, Lx)`` and the live UAVs' cells."""
    maps, ses = core.session.maps, core.session
    shape = (core.Ly, core.Lx)
    cells = ses.grid.cell_of[ses.fleet.current[episode]][ses.fleet.alive[episode]]
    return (maps.certainty[episode].reshape(shape), maps.confirmed[episode].reshape(shape),
            maps.threat[episode].reshape(shape), cells)


def frame(core: SearchCore, mode: str | None) -> str | np.ndarray | None:
    """What ``render()`` returns in ``mode``: text, an RGB array, or nothing."""
    if mode == "ansi":
        return ansi(core)
    if mode == "rgb_array":
        return rgb_array(core)
    return None


def ansi(core: SearchCore, episode: int = 0) -> str:
    """A text picture: a UAV's index (mod 10), ``#`` confirmed, ``x`` threatened, ``:``
    scanned, ``.`` unscanned; a first line with t and the belief metrics."""
    chi, zeta, k, cells = _team(core, episode)
    rows = np.where(chi > 0, ":", ".").astype("<U1")
    rows[k > 0] = "x"
    rows[zeta] = "#"
    alive = np.flatnonzero(core.session.fleet.alive[episode])
    for i, c in zip(alive, cells):
        rows[c // core.Lx, c % core.Lx] = str(i % 10)
    head = (f"t={core.t} found={int(zeta.sum())} U={float((1 - chi).mean()):.3f} "
            f"alive={alive.size}")
    return "\n".join([head, *("".join(r) for r in rows[::-1])])


def rgb_array(core: SearchCore, episode: int = 0) -> np.ndarray:
    """``(Ly * 8, Lx * 8, 3)`` uint8: grey darkens with certainty, red is threat, green
    confirmed, blue the live UAVs."""
    chi, zeta, k, cells = _team(core, episode)
    img = np.repeat((255 * (1 - 0.7 * chi))[..., None], 3, axis=2)
    img[..., 1:] *= (1 - 0.7 * k)[..., None]
    img[zeta] = CONFIRMED_COLOUR
    img = img.reshape(core.Ly * core.Lx, 3)
    img[cells] = UAV_COLOUR
    img = img.reshape(core.Ly, core.Lx, 3)[::-1]
    big = np.repeat(np.repeat(img, CELL_PIXELS, axis=0), CELL_PIXELS, axis=1)
    return np.ascontiguousarray(big.round().astype(np.uint8))

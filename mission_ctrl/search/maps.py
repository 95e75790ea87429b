"""The cognitive maps (paper Sec. II-C) and their updates.

Maps are flat arrays over cells (index ``y * Lx + x``), with any leading batch axes (one
per Monte Carlo run). Under perfect communication every UAV shares the same maps.

- ``target_probability`` P: p(x, y, t), eq. 2, updated by Bayes from scans (eq. 7);
- ``certainty`` chi: eq. 4, ``chi += 0.5 (1 - chi)`` per scan;
- ``threat`` K: k(x, y), eq. 3, known a priori and static;
- ``confirmed`` zeta: eq. 8 (sticky by default: once confirmed, always confirmed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ATTACK_METRICS = ("chebyshev", "euclidean")
CONFIRM_RULES = ("sticky", "literal")


def beta(pc: float, pf: float, theta: float) -> float:
    """Least p from which one positive reading reaches theta (eq. 7 solved for eq. 15)."""
    return theta * pf / (theta * pf + (1.0 - theta) * pc)


def bayes_update(p: np.ndarray, b: np.ndarray, pc: float, pf: float) -> np.ndarray:
    """Posterior target probability after reading ``b`` (1 = detection), eq. 7."""
    # with a perfect sensor (pc = 1 or pf = 0) the branch not taken may be 0/0: ignore it
    with np.errstate(invalid="ignore", divide="ignore"):
        pos = pc * p / (pc * p + pf * (1.0 - p))  # Lambda_1
        neg = (1.0 - pc) * p / ((1.0 - pf) * (1.0 - p) + (1.0 - pc) * p)  # Lambda_2
    return np.where(b, pos, neg)


def certainty_update(chi: np.ndarray) -> np.ndarray:
    """Certainty after one more scan, eq. 4."""
    return chi + 0.5 * (1.0 - chi)


def attack_region(
    Lx: int, Ly: int, x: int, y: int, phi: float, metric: str = "chebyshev"
) -> np.ndarray:
    """Boolean mask over cells within distance ``phi`` of ``(x, y)``."""
    gx, gy = np.meshgrid(np.arange(Lx), np.arange(Ly))  # gx[y, x] = x
    dx, dy = np.abs(gx - x), np.abs(gy - y)
    if metric == "chebyshev":
        inside = np.maximum(dx, dy) <= phi
    elif metric == "euclidean":
        inside = dx * dx + dy * dy <= phi * phi
    else:
        raise ValueError(f"unknown attack-region metric {metric!r}")
    return inside.reshape(-1)


def threat_map(
    Lx: int,
    Ly: int,
    threats: np.ndarray,
    pkill: float | np.ndarray,
    phi: float,
    metric: str = "chebyshev",
) -> np.ndarray:
    """k over cells, eq. 3: ``1 - prod(1 - pkill_j)`` over threats covering the cell.

    ``threats`` holds cell indices; ``pkill`` one value, or one per threat.
    """
    threats = np.asarray(threats, dtype=np.int64).reshape(-1)
    pk = np.broadcast_to(np.asarray(pkill, dtype=float), threats.shape)
    survive = np.ones((Ly, Lx))
    r = int(np.floor(phi))
    for c, p in zip(threats, pk):
        ty, tx = divmod(int(c), Lx)
        # the region lies in the (2r+1)-square around the threat: work on that window only
        x0, y0 = max(tx - r, 0), max(ty - r, 0)
        x1, y1 = min(tx + r + 1, Lx), min(ty + r + 1, Ly)
        region = attack_region(x1 - x0, y1 - y0, tx - x0, ty - y0, phi, metric)
        survive[y0:y1, x0:x1][region.reshape(y1 - y0, x1 - x0)] *= 1.0 - p
    return 1.0 - survive.reshape(-1)


def uncertainty(chi: np.ndarray, chi0: np.ndarray | float = 0.0) -> np.ndarray:
    """Residual uncertainty U(t), eq. 28, over the last axis."""
    chi0 = np.broadcast_to(chi0, chi.shape)
    return (1.0 - chi).sum(axis=-1) / (1.0 - chi0).sum(axis=-1)


@dataclass
class SearchMaps:
    """The shared maps of one or many runs (leading axes are runs)."""

    target_probability: np.ndarray  # P, float
    certainty: np.ndarray  # chi, float
    confirmed: np.ndarray  # zeta, bool
    threat: np.ndarray  # K, float, static

    @classmethod
    def initial(
        cls, threat: np.ndarray, p0: float = 0.5, chi0: float = 0.0, theta: float = 0.95
    ) -> SearchMaps:
        """Prior maps: uniform p0 and chi0 (Sec. V: 0.5 and 0), zeta by eq. 8."""
        threat = np.asarray(threat, dtype=float)
        return cls(
            target_probability=np.full(threat.shape, float(p0)),
            certainty=np.full(threat.shape, float(chi0)),
            confirmed=np.full(threat.shape, float(p0) >= theta),
            threat=threat,
        )

    def apply_scans_in_order(self, runs: np.ndarray, cells: np.ndarray, readings: np.ndarray,
                             pc: float, pf: float, theta: float, confirm: str = "sticky") -> None:
        """Scans applied in the order given; several of one cell in one run one after
        another (the k-th goes in round k; each round is one vectorised update)."""
        runs, cells = np.asarray(runs, np.int64), np.asarray(cells, np.int64)
        readings = np.asarray(readings, bool)
        if runs.size == 0:
            return
        key = runs * self.threat.shape[-1] + cells
        order = np.argsort(key, kind="stable")
        first = np.r_[0, np.flatnonzero(np.diff(key[order])) + 1]
        start = np.repeat(first, np.diff(np.r_[first, key.size]))
        rank = np.empty_like(order)
        rank[order] = np.arange(key.size) - start
        for k in range(int(rank.max()) + 1):
            sel = rank == k
            self.apply_scan(runs[sel], cells[sel], readings[sel], pc, pf, theta, confirm)

    def apply_scan(
        self,
        run: np.ndarray,
        cell: np.ndarray,
        reading: np.ndarray,
        pc: float,
        pf: float,
        theta: float,
        confirm: str = "sticky",
    ) -> None:
        """Apply one scan per entry of ``run``/``cell``/``reading`` (distinct runs).

        Scans of several UAVs in one cell are applied one after another: call once per
        UAV, in UAV order.
        """
        P, chi, zeta = self.target_probability, self.certainty, self.confirmed
        p = bayes_update(P[run, cell], reading, pc, pf)
        P[run, cell] = p
        chi[run, cell] = certainty_update(chi[run, cell])
        hit = p >= theta
        if confirm == "sticky":
            zeta[run, cell] |= hit  # eq. 8, once confirmed stays confirmed
        else:
            zeta[run, cell] = hit  # eq. 8 literally

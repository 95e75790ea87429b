"""A sweep's results against one of its varied keys (``coopsearch sweep --plot KEY``).

One panel per measure (targets found and true confirmations, residual uncertainty U, UAVs
alive, all at T_f), the varied key on the x axis, one line per setting of the other
varied keys and strategy; bars are 95% confidence intervals of the mean over the paired
runs (Student's t). ``inf`` is drawn at the right end, one step beyond the largest finite value.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .output import new_figure, save_figure
from .stats import half_width


def _x(values: list[str]) -> tuple[dict[str, float], list[str]]:
    """Positions of the key's values (evenly spaced, in numeric order) and their labels."""
    def num(v: str) -> float:
        try:
            return float(v)
        except ValueError:
            return math.nan

    ordered = sorted(values, key=lambda v: (math.isnan(num(v)), num(v), v))
    return {v: float(k) for k, v in enumerate(ordered)}, [
        "inf" if num(v) == math.inf else v for v in ordered]


def plot_against(csv_path: Path, key: str, png: Path) -> None:
    """sweep-KEY.png: each measure against ``key``, 95% intervals (Student's t)."""
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    if not rows or key not in rows[0]:
        raise ValueError(f"--plot {key}: not a varied key of this sweep")
    fixed = [c for c in rows[0] if c not in ("setting", "strategy", "run", "found", "true",
                                               "false", "uncertainty", "alive", key)]
    pos, labels = _x(list(dict.fromkeys(r[key] for r in rows)))
    groups = list(dict.fromkeys((tuple(r[c] for c in fixed), r["strategy"]) for r in rows))
    panels = (("found", "targets found at T_f (dashed: true)"),
              ("uncertainty", "residual uncertainty U(T_f)"), ("alive", "UAVs alive at T_f"))
    fig = new_figure((15, 4.8), layout="constrained")
    axes = fig.subplots(1, 3)
    for n, (others, strategy) in enumerate(groups):
        mine = [r for r in rows if r["strategy"] == strategy
                and tuple(r[c] for c in fixed) == others]
        name = ", ".join([strategy] + [f"{c}={v}" for c, v in zip(fixed, others)])
        for ax, (metric, _) in zip(axes, panels):
            for m, style in ((metric, "-o"), ("true", "--") if metric == "found" else (None, None)):
                if m is None:
                    continue
                xs, means, halves = [], [], []
                for v in pos:
                    vals = np.array([float(r[m]) for r in mine if r[key] == v])
                    if vals.size:
                        xs.append(pos[v])
                        means.append(vals.mean())
                        halves.append(half_width(vals))
                ax.errorbar(xs, means, yerr=halves, fmt=style, capsize=3, color=f"C{n % 10}",
                            label=name if m == metric else None)
    for ax, (_, title) in zip(axes, panels):
        ax.set_xticks(range(len(labels)))
        ax.set_xticklabels(labels)
        ax.set_xlabel(key)
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"against {key}: mean over paired runs, bars = 95% confidence interval "
                 "(Student's t)")
    save_figure(fig, png, dpi=110)

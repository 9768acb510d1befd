"""sweep.png: the groups of a sweep side by side, one panel per headline metric."""
from __future__ import annotations

import math

import numpy as np

from tools.figures.common import plt, save


def sweep_figure(result: dict, metrics: list[str], path, *, title: str = "",
                 references: list[dict] | None = None) -> None:
    """Bars = group means with 95 % CI error bars, dots = the cells of each group.

    ``result`` is sweep.json's dict; ``metrics`` the metric names to show (one panel each);
    ``references[i]`` maps metric names to a target value of group i (e.g. the configured
    reward), drawn as a dashed line across its bar. A group without a value for a metric
    shows no bar in that panel.
    """
    references = references or [{} for _ in result["groups"]]
    groups = result["groups"]
    cells = {c["name"]: c for c in result["cells"]}
    n = max(1, len(metrics))
    cols = min(3, n)
    rows = math.ceil(n / cols)
    width = max(4.2, 0.55 * len(groups) + 1.5)
    fig, axes = plt.subplots(rows, cols, figsize=(width * cols, 3.6 * rows + 0.6),
                             layout="constrained", squeeze=False)
    x = np.arange(len(groups))
    for ax, name in zip(axes.flat, metrics):
        for i, g in enumerate(groups):
            m = g["metrics"].get(name, {})
            if m.get("mean") is None:
                continue
            ci = m.get("ci95")
            ax.bar(i, m["mean"], yerr=ci if ci is not None else None, color=f"C{i % 10}",
                   alpha=0.75, capsize=4)
            pts = [sample.get(name) for c in g["cells"]
                   for sample in (cells[c].get("samples") or [cells[c]["metrics"]])]
            pts = [p for p in pts if p is not None]
            jitter = np.linspace(-0.18, 0.18, len(pts)) if len(pts) > 1 else np.zeros(len(pts))
            ax.plot(i + jitter, pts, "o", color="k", ms=3.5, alpha=0.8)
            if name in references[i]:
                ax.hlines(references[i][name], i - 0.45, i + 0.45, colors="k",
                          linestyles="--", lw=1.2)
        ax.set_xticks(x, [g["label"] for g in groups], fontsize=8, rotation=30, ha="right")
        ax.set_title(name, fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        ax.axhline(0, color="k", lw=0.6)
    for ax in list(axes.flat)[len(metrics):]:
        ax.set_visible(False)
    sizes = sorted({g["n"] for g in groups})
    fig.suptitle(title or f"walter sweep: {result['command']}, {len(groups)} groups, "
                 f"n = {'/'.join(map(str, sizes))} runs per group (bars: mean ± 95 % CI; "
                 "dots: runs; dashes: configured value)", fontsize=10)
    save(fig, path)

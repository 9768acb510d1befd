"""Figure of ``walter compare``: compare.png, bars with 95 % CIs per behaviour metric."""
from __future__ import annotations

import numpy as np

from tools.experiments.compare import TASKS
from tools.figures.common import clipped_yerr, plt, save


def figure(result: dict, path) -> None:
    """One panel per behaviour metric of ``tools.experiments.compare.TASKS``, one bar per
    (run, group): bars from 0, CIs cut to the quantity's range (counts >= 0, fractions in
    [0, 1]); a group without data has no bar."""
    bars = [(f"{label} {g}", k, g, b) for k, (label, r) in enumerate(result.items())
            for g, b in r["groups"].items()]
    fig, axes = plt.subplots(1, len(TASKS), figsize=(3.4 * len(TASKS), 4.6),
                             layout="constrained")
    x = np.arange(len(bars))
    colors = [f"C{k % 10}" for _, k, _, _ in bars]   # one colour per run, initial paler
    alphas = [0.45 if g == "initial" else 1.0 for _, _, g, _ in bars]
    for ax, (key, module, title) in zip(axes, TASKS):
        mean = np.array([b[key]["mean"] for *_, b in bars], dtype=float)   # None -> nan
        ci = np.array([b[key]["ci95"] for *_, b in bars], dtype=float)
        yerr = clipped_yerr(mean, ci, 0.0, 1.0 if key.endswith("fraction") else None)
        for xi, m, err, col, a in zip(x, mean, yerr.T, colors, alphas):
            if np.isfinite(m):
                ax.bar(xi, m, yerr=err[:, None], color=col, alpha=a, capsize=3)
        ax.set_xticks(x, [n for n, *_ in bars], fontsize=8, rotation=50, ha="right")
        ax.set_title(f"{title}\n({module} active)", fontsize=9)
        ax.set_ylim(bottom=0)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("walter compare: mean per episode with that module active, 95 % CI "
                 "(initial = first window, paler; learned = last window)", fontsize=10)
    save(fig, path)

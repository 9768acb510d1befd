"""Matplotlib figures, written atomically as PNG."""
from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy import stats  # noqa: E402

from tools.experiments import io as wio  # noqa: E402
from tools.experiments.stats import moving_average  # noqa: E402


def save(fig, path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    wio.write_bytes(path, buf.getvalue())


def clipped_yerr(mean, ci, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """Whisker lengths (2, n) for ``errorbar``/``bar(yerr=)``: mean ± ci cut to the
    quantity's range [lo, hi] (a count cannot go below 0, a fraction above 1); NaN
    (no interval) → 0."""
    mean = np.asarray(mean, float)
    ci = np.nan_to_num(np.asarray(ci, float))
    low = mean - ci if lo is None else np.maximum(mean - ci, lo)
    high = mean + ci if hi is None else np.minimum(mean + ci, hi)
    return np.maximum(np.nan_to_num(np.stack([mean - low, high - mean])), 0.0)


def _band(ax, x, runs: np.ndarray, label: str, color) -> None:
    """Mean curve over runs (n_seeds, n) with a 95% t-interval band."""
    mean = runs.mean(axis=0)
    ax.plot(x, mean, label=label, color=color, lw=1.6)
    if runs.shape[0] > 1:
        half = stats.t.ppf(0.975, runs.shape[0] - 1) * runs.std(axis=0, ddof=1) / np.sqrt(runs.shape[0])
        ax.fill_between(x, mean - half, mean + half, color=color, alpha=0.2, lw=0)


def fig6(curves: dict[str, dict[str, np.ndarray]], episodes: np.ndarray, eval_episodes: np.ndarray,
         path, *, title: str = "") -> None:
    """The three panels of the paper's Fig. 6: reward per step, RMS reward error and RMS
    value error vs episodes; one curve + 95% CI band (over seeds) per learner.

    ``curves[learner][name]`` is (n_seeds, n) for each curve name.
    """
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    colors = plt.cm.tab10(np.linspace(0, 1, 10))
    window = max(1, len(episodes) // 50)
    for i, (learner, c) in enumerate(curves.items()):
        col = colors[i % 10]
        _band(axes[0], episodes, moving_average(c["reward_per_step"], window), learner, col)
        _band(axes[1], eval_episodes, c["rms_reward_error"], learner, col)
        _band(axes[2], eval_episodes, c["rms_value_error"], learner, col)
    labels = (f"average reward per step ({window}-episode moving average)",
              "RMS error of reward estimates", "RMS error of value functions")
    for ax, lab in zip(axes, labels):
        ax.set_xlabel("episode")
        ax.set_title(lab, fontsize=10)
        ax.grid(alpha=0.3)
    axes[1].set_ylim(bottom=0)
    axes[2].set_ylim(bottom=0)
    axes[0].legend(fontsize=8, loc="lower right")
    if title:
        fig.suptitle(title, fontsize=10)
    save(fig, path)

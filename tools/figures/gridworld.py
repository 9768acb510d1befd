"""The grid-world figure (paper Fig. 6): reward per step, reward error, value error."""
from __future__ import annotations

import numpy as np
from scipy import stats

from matplotlib.ticker import NullFormatter

from tools.figures.common import plt, save

PANELS = (("reward_per_step", "average reward per step"),
          ("rms_reward_error", "RMS error of reward estimates"),
          ("rms_value_error", "RMS error of value functions (vs Q^π of the behaviour)"))


def title(cfg) -> str:
    """One line describing the run of ``cfg`` (a GridRunConfig)."""
    foods = ",".join(map(str, cfg.active_foods))
    return (f"grid world: {len(cfg.seeds)} seeds × {cfg.episodes:,} episodes, foods per episode "
            f"{{{foods}}} + 1 predator, reward noise s.d. {cfg.reward_noise:g}; "
            "mean and 95% CI over seeds")


def _band(ax, x, runs: np.ndarray, label: str, color) -> None:
    """Mean curve over runs (n_seeds, n) with a 95% t-interval band."""
    mean = runs.mean(axis=0)
    ax.plot(x, mean, label=label, color=color, lw=1.5)
    if runs.shape[0] > 1:
        half = stats.t.ppf(0.975, runs.shape[0] - 1) * runs.std(axis=0, ddof=1) / np.sqrt(runs.shape[0])
        ax.fill_between(x, mean - half, mean + half, color=color, alpha=0.2, lw=0)


def log_bins(per_episode: np.ndarray, n_bins: int = 60, first: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Means of ``per_episode`` (n_seeds, n) over bins of episodes: the first ``first``
    episodes, then log-spaced bins; returns the bins' mean episode (1-based) and the
    binned values (n_seeds, at most n_bins + 1)."""
    n = per_episode.shape[-1]
    first = min(first, n)
    edges = np.unique(np.concatenate([[0], np.geomspace(first, n, n_bins).round()]).astype(int))
    sums = np.add.reduceat(per_episode, edges[:-1], axis=-1)
    widths = np.diff(edges)
    centres = (edges[:-1] + edges[1:] - 1) / 2 + 1
    return centres, sums / widths


def fig6(curves: dict[str, dict[str, np.ndarray]], episodes: np.ndarray, eval_episodes: np.ndarray,
         path, *, title: str = "") -> None:
    """The three panels of the paper's Fig. 6 against episodes (log axis, so the fast
    early learning and the slow convergence both show); one curve + 95% CI band (over
    seeds) per learner. ``curves[learner][name]`` is (n_seeds, n) for each curve name;
    the reward per step is averaged over log-spaced bins of episodes."""
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.4))
    colors = plt.cm.tab10(np.arange(10))
    means = []
    for i, (learner, c) in enumerate(curves.items()):
        col = colors[i % 10]
        x, binned = log_bins(c["reward_per_step"])
        _band(axes[0], x, binned, learner, col)
        means.append(binned.mean(axis=0))
        _band(axes[1], eval_episodes, c["rms_reward_error"], learner, col)
        _band(axes[2], eval_episodes, c["rms_value_error"], learner, col)
    for ax, (_, label) in zip(axes, PANELS):
        ax.set_xlabel("episode")
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    lo, hi = min(m.min() for m in means), max(m.max() for m in means)
    axes[0].set_ylim(lo - 0.1 * (hi - lo) - 0.01, hi + 0.1 * (hi - lo) + 0.01)   # the means, not the bands
    axes[1].set_ylim(bottom=0)
    axes[2].set_ylim(bottom=0)
    axes[0].legend(fontsize=8, loc="upper left")
    if title:
        fig.suptitle(title, fontsize=10)
    save(fig, path)

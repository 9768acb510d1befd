"""Figures of ``walter train``: fig8.png (rewards), fig9.png (values, policies), learning.png.

State-space maps: litter and obstacle states are drawn egocentrically from above — the
avatar at the bottom centre looking up, objects to its LEFT drawn on the left, radius =
log-distance bin (0 near … 20 = beyond 20 m), angle = bearing bin (±50°). Walkway states
are a rectangle: heading relative to the walkway (x, degrees, left turned = positive)
by lateral offset (y, metres, left of the centre line = positive).
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from modules.agent import ModularAgent  # noqa: E402
from modules.constants import MODULES  # noqa: E402
from modules.discretize import angle_edges, heading_edges, offset_edges  # noqa: E402
from tools.figures.common import save  # noqa: E402
from tools.experiments.stats import moving_average  # noqa: E402

N_BINS = 21
POLICY_COLORS = ListedColormap(["#1f4fd6", "#86a8f0", "#a6e39a", "#f19a9a", "#d62020"])
"""Actions 0..4 (−15, −7.5, 0, +7.5, +15 deg): right turns blue, straight light green,
left turns red (the paper's Fig. 9 coding)."""
ACTION_LABELS = ("right 15°", "right 7.5°", "straight", "left 7.5°", "left 15°")


def _mesh(module: str):
    """Plot-coordinate mesh (22, 22) X, Y for a module's 21 x 21 state grid."""
    if module == "walkway":
        h, o = np.degrees(heading_edges()), offset_edges()
        return np.meshgrid(h, o)   # rows = offset bins, columns = heading bins
    r = np.arange(N_BINS + 1, dtype=float)
    th = angle_edges()
    rr, tt = np.meshgrid(r, th, indexing="ij")   # rows = distance bins, columns = angle bins
    return -rr * np.sin(tt), rr * np.cos(tt)


def state_map(ax, module: str, values: np.ndarray, *, cmap="viridis", vmin=None, vmax=None,
              title: str = ""):
    """Draw (441,) per-state values (NaN = unvisited, grey) on ``ax``; returns the mesh."""
    X, Y = _mesh(module)
    grid = np.ma.masked_invalid(np.asarray(values, float).reshape(N_BINS, N_BINS))
    ax.set_facecolor("0.85")
    mesh = ax.pcolormesh(X, Y, grid, cmap=cmap, vmin=vmin, vmax=vmax, shading="flat")
    if module == "walkway":
        ax.set_xlabel("heading rel. walkway (deg, + left)", fontsize=8)
        ax.set_ylabel("offset (m, + left)", fontsize=8)
    else:
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([0, 7, 14, 20], ["0", "1.6", "6", "20 m"], fontsize=7)
        ax.set_ylabel("distance (log bins)", fontsize=8)
    ax.set_title(title, fontsize=9)
    return mesh


def _per_state(weights: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(441,) weighted mean over actions of values (441, 5); NaN where weights sum to 0."""
    w = weights.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(w > 0, (weights * values).sum(axis=1) / w, np.nan)


def fig8(agent: ModularAgent, configured: dict[str, float], rows: list[dict], path) -> None:
    """Fig. 8: (A) true vs estimated reward per state, (B) normalised error over episodes."""
    fig, axes = plt.subplots(3, 3, figsize=(14, 12), gridspec_kw={"height_ratios": [1, 1, 0.7]},
                             layout="constrained")
    for i, m in enumerate(MODULES):
        v = agent.visits[i]
        with np.errstate(invalid="ignore", divide="ignore"):
            true = _per_state(v, np.where(v > 0, agent.true_sum[i] / np.maximum(v, 1), 0))
        est = _per_state(v, agent.r_hat[i])
        hi = max(abs(configured[m]), 1e-9)
        lo = min(0.0, configured[m])
        kw = dict(cmap="magma", vmin=lo, vmax=hi)
        mesh = state_map(axes[0, i], m, true, title=f"{m}: true reward (empirical, "
                         f"configured {configured[m]:g})", **kw)
        state_map(axes[1, i], m, est, title=f"{m}: estimated reward r̂ (visit-weighted)", **kw)
        fig.colorbar(mesh, ax=axes[:2, i], shrink=0.6, location="bottom")
        ep = [r["episode"] + 1 for r in rows]
        err = [r["normalised_rms_error"][m] for r in rows]
        axes[2, i].plot(ep, err, color="C3")
        axes[2, i].set_xlabel("episode")
        axes[2, i].set_ylabel("normalised RMS error of r̂")
        axes[2, i].set_ylim(bottom=0)
        axes[2, i].grid(alpha=0.3)
        axes[2, i].set_title(f"{m}: accuracy of the estimates", fontsize=9)
    fig.suptitle("Fig. 8 — reward estimates learned from the global reward only "
                 f"({len(rows)} episodes; grey = never visited)", fontsize=11)
    save(fig, path)


def fig9(agent: ModularAgent, path) -> None:
    """Fig. 9: (A) V(s) = max_a Q(s, a) initial / final, (B) greedy policy initial / final."""
    fig, axes = plt.subplots(2, 6, figsize=(26, 8), layout="constrained")
    for i, m in enumerate(MODULES):
        visited = agent.visits[i].sum(axis=1) > 0
        for row, (q, when) in enumerate(((agent.q_init[i], "initial"), (agent.q[i], "final"))):
            v = q.max(axis=1)
            mesh = state_map(axes[row, i], m, v, cmap="viridis",
                             title=f"(A) {m}: V̂(s) {when}")
            fig.colorbar(mesh, ax=axes[row, i], shrink=0.7, location="bottom")
            pol = q.argmax(axis=1).astype(float)
            if when == "final":
                pol = np.where(visited, pol, np.nan)
            state_map(axes[row, 3 + i], m, pol, cmap=POLICY_COLORS, vmin=-0.5, vmax=4.5,
                      title=f"(B) {m}: policy π̂(s) {when}")
    handles = [plt.Rectangle((0, 0), 1, 1, color=POLICY_COLORS(k)) for k in range(5)]
    fig.legend(handles, ACTION_LABELS, loc="outside lower center", ncol=5, fontsize=10)
    fig.suptitle("Fig. 9 — value functions and policies: top row initial (random), bottom "
                 "row after learning (unvisited states grey in the final policy)", fontsize=11)
    save(fig, path)


def _series(rows, key, module=None):
    """(episodes, values) of ``key`` over the episodes where ``module`` was active."""
    pick = [r for r in rows if (module is None or module in r["active"])
            and r.get(key) is not None]
    return (np.array([r["episode"] + 1 for r in pick]),
            np.array([float(r[key]) for r in pick], float))


def learning(rows: list[dict], configured: dict[str, float], path) -> None:
    """Per-episode metrics with moving averages (window ~ n/20)."""
    fig, axes = plt.subplots(2, 4, figsize=(19, 8), layout="constrained")
    window = max(1, len(rows) // 20)
    panels = [("return_G", None, "return G per episode (active modules)"),
              ("litter_collected", "litter", "litter collected (litter active)"),
              ("obstacle_hit_steps", "obstacle", "steps hitting an obstacle (obstacle active)"),
              ("on_walkway_fraction", "walkway", "fraction of steps on the walkway (walkway active)"),
              ("obstacle_hit_fraction", "obstacle",
               "obstacles hit / obstacles passed within 1 m (obstacle active)")]
    metric_axes = list(axes[0]) + [axes[1, 0]]
    for ax, (key, module, title) in zip(metric_axes, panels):
        x, y = _series(rows, key, module)
        if len(x):
            ax.plot(x, y, ".", color="0.6", ms=3)
            ax.plot(x, moving_average(y, window), color="C0", lw=1.8,
                    label=f"{window}-episode moving average")
            ax.legend(fontsize=8)
        else:
            ax.text(0.5, 0.5, "no episodes with data", ha="center", va="center",
                    transform=ax.transAxes, color="0.4")
        ax.set_title(title, fontsize=10)
    ep = np.array([r["episode"] + 1 for r in rows])
    for k, m in enumerate(MODULES):
        err = np.array([r["normalised_rms_error"][m] for r in rows], float)
        est = np.array([r["mean_estimate_on_paid"][m] for r in rows], float)
        axes[1, 1].plot(ep, err, color=f"C{k}", label=m)
        axes[1, 2].plot(ep, est, color=f"C{k}", label=f"{m} (true {configured[m]:g})")
        axes[1, 2].axhline(configured[m], color=f"C{k}", ls="--", lw=1)
    axes[1, 1].set_title("normalised RMS error of r̂", fontsize=10)
    axes[1, 1].set_ylim(bottom=0)
    axes[1, 2].set_title("mean r̂ per payment on paid pairs (dashed: true)", fontsize=10)
    tau = np.array([r.get("tau", np.nan) for r in rows], float)
    axes[1, 3].plot(ep, tau, color="C3")
    axes[1, 3].set_title("softmax temperature τ (Eq. 9)", fontsize=10)
    axes[1, 3].set_ylim(bottom=0)
    for ax in axes.flat:
        ax.set_xlabel("episode")
        ax.grid(alpha=0.3)
    axes[1, 1].legend(fontsize=8)
    axes[1, 2].legend(fontsize=8)
    save(fig, path)


def write_all(out, agent: ModularAgent, summary: dict) -> None:
    """fig8.png, fig9.png and learning.png into ``out``."""
    configured = {m: summary["reward_estimates"][m]["configured_reward"] for m in MODULES}
    rows = summary["episodes"]
    fig8(agent, configured, rows, out / "fig8.png")
    fig9(agent, out / "fig9.png")
    learning(rows, configured, out / "learning.png")

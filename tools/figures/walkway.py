"""Figures of ``walter train``: fig8.png (rewards), fig9.png (values, policies), learning.png.

State-space maps: litter and obstacle states are drawn egocentrically from above — the
avatar at the bottom centre looking up, objects to its LEFT drawn on the left, radius =
log-distance bin (labelled in metres from ``modules.discretize.distance_edges``: 0 near …
the outer ring beyond 20 m), angle = bearing bin (labelled in degrees, ±50°). Walkway
states are a rectangle: heading relative to the walkway (x, degrees, left turned =
positive) by lateral offset (y, metres, left of the centre line = positive). Episodes
are numbered from 0 everywhere, as in summary.json and ``walter replay --episode``.
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402

from modules.agent import ModularAgent  # noqa: E402
from modules.constants import MODULES  # noqa: E402
from modules.discretize import angle_edges, distance_edges, heading_edges, offset_edges  # noqa: E402
from tools.figures.common import save  # noqa: E402
from tools.experiments.stats import moving_average  # noqa: E402

N_BINS = 21
POLICY_COLORS = ListedColormap(["#1f4fd6", "#86a8f0", "#a6e39a", "#f19a9a", "#d62020"])
"""Actions 0..4 (−15, −7.5, 0, +7.5, +15 deg): right turns blue, straight light green,
left turns red (the paper's Fig. 9 coding)."""
ACTION_LABELS = ("right 15°", "right 7.5°", "straight", "left 7.5°", "left 15°")
UNVISITED = ListedColormap(["0.85"])
DISTANCE_TICK_BINS = (0, 5, 10, 15, 20)
"""Distance bin edges labelled on the fans (radius = bin index; edge 21 is infinity)."""
ANGLE_TICKS_DEG = (-50, -25, 0, 25, 50)
HEADING_TICKS_DEG = (-180, -90, 0, 90, 180)
OFFSET_TICKS_M = (-2, -1, 0, 1, 2)


def _mesh(module: str):
    """Plot-coordinate mesh (22, 22) X, Y for a module's 21 x 21 state grid."""
    if module == "walkway":
        h, o = np.degrees(heading_edges()), offset_edges()
        return np.meshgrid(h, o)   # rows = offset bins, columns = heading bins
    r = np.arange(N_BINS + 1, dtype=float)
    th = angle_edges()
    rr, tt = np.meshgrid(r, th, indexing="ij")   # rows = distance bins, columns = angle bins
    return -rr * np.sin(tt), rr * np.cos(tt)


def _fan_ticks(ax) -> None:
    """Real-unit labels on an object fan: distances (m) along its right edge, bearings
    (deg, + = left) around its rim; the axes themselves are hidden."""
    d = distance_edges()
    right = angle_edges()[0]   # the fan's right edge (-50 deg) is drawn on the right
    normal = np.array([np.cos(right), np.sin(right)])   # outward, perpendicular to that edge
    for k in DISTANCE_TICK_BINS:
        x, y = -k * np.sin(right), k * np.cos(right)
        ax.plot([x, x + 0.6 * normal[0]], [y, y + 0.6 * normal[1]], color="0.3", lw=0.8)
        label = f"{d[k]:.2g} m" if k == DISTANCE_TICK_BINS[-1] else f"{d[k]:.2g}"
        ax.text(x + 0.9 * normal[0], y + 0.9 * normal[1], label, fontsize=7, ha="left",
                va="top", color="0.2")
    rim = N_BINS + 0.4
    for a in ANGLE_TICKS_DEG:
        t = np.deg2rad(a)
        ax.plot([-N_BINS * np.sin(t), -rim * np.sin(t)], [N_BINS * np.cos(t), rim * np.cos(t)],
                color="0.3", lw=0.8)
        label = "0°" if a == 0 else f"{a:+d}°"
        ax.text(-(rim + 1.4) * np.sin(t), (rim + 1.4) * np.cos(t), label, fontsize=7,
                ha="center", va="center", rotation=a, color="0.2")
    ax.set_xlim(-N_BINS * 0.88, N_BINS * 0.98)
    ax.set_ylim(-1.0, N_BINS + 3.0)
    ax.set_aspect("equal")
    ax.set_axis_off()


def state_map(ax, module: str, values: np.ndarray, *, cmap="viridis", vmin=None, vmax=None,
              title: str = ""):
    """Draw (441,) per-state values (NaN = unvisited, grey) on ``ax``; returns the mesh.

    Objects: a fan, avatar at the bottom centre looking up, radius = log-distance bin
    with distance labels in metres, angle = bearing with labels in degrees (+ = left; the
    outermost angle bins also hold everything beyond ±50°). Walkway: heading (deg) by
    offset (m), the offset bins at ±2 m also hold everything beyond.
    """
    X, Y = _mesh(module)
    grid = np.ma.masked_invalid(np.asarray(values, float).reshape(N_BINS, N_BINS))
    ax.pcolormesh(X, Y, np.zeros(grid.shape), cmap=UNVISITED, shading="flat")
    mesh = ax.pcolormesh(X, Y, grid, cmap=cmap, vmin=vmin, vmax=vmax, shading="flat")
    if module == "walkway":
        ax.set_xticks(HEADING_TICKS_DEG, [f"{h:+d}°" if h else "0°" for h in HEADING_TICKS_DEG],
                      fontsize=7)
        ax.set_yticks(OFFSET_TICKS_M, [f"{o:+d}" if o else "0" for o in OFFSET_TICKS_M],
                      fontsize=7)
        ax.set_xlabel("heading rel. walkway (+ = turned left)", fontsize=7)
        ax.set_ylabel("offset from centre (m, + = left)", fontsize=7)
        ax.set_box_aspect(0.62)
    else:
        _fan_ticks(ax)
    ax.set_title(title, fontsize=8)
    return mesh


def _per_state(weights: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(441,) weighted mean over actions of values (441, 5); NaN where weights sum to 0."""
    w = weights.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(w > 0, (weights * values).sum(axis=1) / w, np.nan)


def fig8(agent: ModularAgent, configured: dict[str, float], rows: list[dict], path) -> None:
    """Fig. 8: (A) true vs estimated reward per state, (B) normalised error over episodes."""
    fig, axes = plt.subplots(3, 3, figsize=(12.5, 11), gridspec_kw={"height_ratios": [1, 1, 0.7]},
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
        fig.colorbar(mesh, ax=axes[:2, i], shrink=0.6, location="bottom", label="reward")
        ep = [r["episode"] for r in rows]
        err = [r["normalised_rms_error"][m] for r in rows]
        axes[2, i].plot(ep, err, color="C3")
        axes[2, i].set_xlabel("episode (0-based)")
        axes[2, i].set_ylabel("normalised RMS error of r̂")
        axes[2, i].set_ylim(bottom=0)
        axes[2, i].grid(alpha=0.3)
        axes[2, i].set_title(f"{m}: accuracy of the estimates", fontsize=9)
    fig.suptitle("Fig. 8 — reward estimates learned from the global reward only "
                 f"({len(rows)} episodes; grey = never visited)", fontsize=11)
    save(fig, path)


def fig9(agent: ModularAgent, path, *, episodes: int | None = None) -> None:
    """Fig. 9, one row per module: (A) V(s) = max_a Q(s, a) initial and final (one colour
    scale per module), (B) greedy policy initial and final (unvisited states grey)."""
    fig, axes = plt.subplots(len(MODULES), 4, figsize=(12.5, 7.8), layout="constrained")
    after = "final" if episodes is None else f"after {episodes} episodes"
    for i, m in enumerate(MODULES):
        visited = agent.visits[i].sum(axis=1) > 0
        v_init, v_final = agent.q_init[i].max(axis=1), agent.q[i].max(axis=1)
        lo = float(min(v_init.min(), v_final.min()))
        hi = float(max(v_init.max(), v_final.max()))
        mesh = state_map(axes[i, 0], m, v_init, vmin=lo, vmax=hi, title=f"(A) {m}: V̂(s) initial")
        state_map(axes[i, 1], m, v_final, vmin=lo, vmax=hi, title=f"(A) {m}: V̂(s) {after}")
        fig.colorbar(mesh, ax=axes[i, :2], shrink=0.8, pad=0.01, label="V̂ = max_a Q")
        for col, (q, when) in ((2, (agent.q_init[i], "initial")), (3, (agent.q[i], after))):
            pol = q.argmax(axis=1).astype(float)
            if col == 3:
                pol = np.where(visited, pol, np.nan)
            state_map(axes[i, col], m, pol, cmap=POLICY_COLORS, vmin=-0.5, vmax=4.5,
                      title=f"(B) {m}: greedy policy {when}")
        axes[i, 3].set_title(f"(B) {m}: greedy policy {after}\n"
                             f"({int(visited.sum())} of {N_BINS * N_BINS} states visited)",
                             fontsize=8)
    handles = [plt.Rectangle((0, 0), 1, 1, color=POLICY_COLORS(k)) for k in range(5)]
    fig.legend(handles, ACTION_LABELS, loc="outside lower center", ncol=5, fontsize=9,
               title="greedy action (heading change)", title_fontsize=9)
    fig.suptitle("Fig. 9 — value functions and policies per module. Fans: the avatar at the "
                 "bottom looking up, distance (m, log scale) × bearing (+ = left);\nwalkway: "
                 "heading × offset. Initial = the random tables; grey = never visited", fontsize=10)
    save(fig, path)


TASK_SETS = ("litter+obstacle+walkway", "litter+obstacle", "litter+walkway", "obstacle+walkway",
             "litter", "obstacle", "walkway")
TASK_SET_COLORS = dict(zip(TASK_SETS, ("#222222", "#d62728", "#1f77b4", "#2ca02c", "#9467bd",
                                       "#ff7f0e", "#17becf")))
"""One colour per set of active modules (the activation protocol draws one per episode)."""


def task_set(row: dict) -> str:
    """The episode's active modules in MODULES order, joined by '+'."""
    return "+".join(m for m in MODULES if m in row["active"])


def _series(rows, key, module=None):
    """(episodes, values, task sets) of ``key`` over the episodes where ``module`` was active."""
    pick = [r for r in rows if (module is None or module in r["active"])
            and r.get(key) is not None]
    return (np.array([r["episode"] for r in pick]),
            np.array([float(r[key]) for r in pick], float),
            np.array([task_set(r) for r in pick], dtype=object))


def _by_task_set(ax, x, y, sets, window: int, *, per_set_average: bool) -> None:
    """Points coloured by task set; moving averages per set or over all points."""
    for name in TASK_SETS:
        on = sets == name
        if not on.any():
            continue
        col = TASK_SET_COLORS[name]
        ax.plot(x[on], y[on], ".", color=col, ms=5, alpha=0.7, clip_on=False,
                label=name if per_set_average and window == 1 else None)
        if per_set_average and window > 1:
            ax.plot(x[on], moving_average(y[on], window), color=col, lw=1.6,
                    label=f"{name} ({window}-ep. mean)")
    if not per_set_average and window > 1:
        ax.plot(x, moving_average(y, window), color="darkgoldenrod", lw=1.8,
                label=f"{window}-episode mean (all task sets)")


def learning(rows: list[dict], configured: dict[str, float], path) -> None:
    """Per-episode metrics (episodes 0-based as in summary.json), every point coloured by
    the episode's active task set; moving averages over ~n/20 episodes."""
    fig, axes = plt.subplots(2, 4, figsize=(17, 8), layout="constrained")
    window = max(1, len(rows) // 20)
    panels = [("return_G", None, "return G per episode = Σ rewards of the ACTIVE modules:\n"
               "it jumps with the task set (obstacle pays per step)"),
              ("litter_collected", "litter", "litter collected (litter active)"),
              ("obstacle_hit_steps", "obstacle", "steps hitting an obstacle (obstacle active)"),
              ("on_walkway_fraction", "walkway", "fraction of steps on the walkway (walkway active)"),
              ("obstacle_hit_fraction", "obstacle",
               "obstacles hit / obstacles passed within 1 m (obstacle active)")]
    metric_axes = list(axes[0]) + [axes[1, 0]]
    for ax, (key, module, title) in zip(metric_axes, panels):
        x, y, sets = _series(rows, key, module)
        if len(x):
            _by_task_set(ax, x, y, sets, window, per_set_average=key == "return_G")
            if key == "return_G":
                ax.legend(fontsize=7, loc="best", title="active task set", title_fontsize=7)
            elif window > 1:
                ax.legend(fontsize=7, loc="best")
        else:
            ax.text(0.5, 0.5, "no episodes with data", ha="center", va="center",
                    transform=ax.transAxes, color="0.4")
        ax.set_title(title, fontsize=9)
        ax.set_ylim(bottom=0)
    ep = np.array([r["episode"] for r in rows])
    for k, m in enumerate(MODULES):
        err = np.array([r["normalised_rms_error"][m] for r in rows], float)
        est = np.array([r["mean_estimate_on_paid"][m] for r in rows], float)
        axes[1, 1].plot(ep, err, color=f"C{k}", label=m)
        axes[1, 2].plot(ep, est, color=f"C{k}", label=f"{m} (true {configured[m]:g})")
        axes[1, 2].axhline(configured[m], color=f"C{k}", ls="--", lw=1)
    axes[1, 1].set_title("normalised RMS error of r̂", fontsize=9)
    axes[1, 1].set_ylim(bottom=0)
    axes[1, 2].set_title("mean r̂ per payment on paid pairs (dashed: true)", fontsize=9)
    axes[1, 2].set_ylim(bottom=0)
    tau = np.array([r.get("tau", np.nan) for r in rows], float)
    axes[1, 3].plot(ep, tau, color="C3")
    axes[1, 3].set_title("softmax temperature τ (Eq. 9)", fontsize=9)
    axes[1, 3].set_ylim(bottom=0)
    for ax in axes.flat:
        ax.set_xlabel("episode (0-based, as in summary.json)", fontsize=8)
        ax.grid(alpha=0.3)
    axes[1, 1].legend(fontsize=8)
    axes[1, 2].legend(fontsize=8)
    sets = [task_set(r) for r in rows]
    counts = ", ".join(f"{n} {sets.count(n)}" for n in TASK_SETS if n in sets)
    fig.suptitle(f"Learning over {len(rows)} episodes; points coloured by the active task set "
                 f"as in the first panel (episodes: {counts})", fontsize=10)
    save(fig, path)


def write_all(out, agent: ModularAgent, summary: dict) -> None:
    """fig8.png, fig9.png and learning.png into ``out``."""
    configured = {m: summary["reward_estimates"][m]["configured_reward"] for m in MODULES}
    rows = summary["episodes"]
    fig8(agent, configured, rows, out / "fig8.png")
    fig9(agent, out / "fig9.png", episodes=len(rows))
    learning(rows, configured, out / "learning.png")

"""Figures of ``walter eval-gaze``: Fig. 3B bars and the fixation contact sheet."""
from __future__ import annotations

import cv2
import numpy as np

from modules.vision import annotate
from tools.experiments import io as wio
from tools.figures.common import clipped_yerr, plt, save

COLOURS = {"uncertainty": "#1f77b4", "round-robin": "#ff7f0e", "random": "#7f7f7f"}
PANELS = (("reward_per_step", "reward per step", None),
          ("litter_per_episode", "litter / episode", (0.0, None)),
          ("obstacle_hits_per_episode", "obstacles hit / episode", (0.0, None)),
          ("on_walkway_fraction", "fraction of steps on walkway", (0.0, 1.0)))
"""(metric, title, range of the quantity or None). Bounded ones are bars from 0 with the
CIs cut to the range; reward per step (no natural 0 in view) is dots with whiskers on a
zoomed axis, where a bar's length would mislead."""


def fig3b(summary: dict, path) -> None:
    """Noise levels x schedulers with 95% CIs, one panel per metric (see PANELS)."""
    res = summary["results"]
    noises = list(res)
    scheds = list(res[noises[0]])
    fig, axes = plt.subplots(1, len(PANELS), figsize=(3.6 * len(PANELS), 3.6),
                             layout="constrained")
    width = 0.8 / len(scheds)
    x = np.arange(len(noises))
    for ax, (key, title, bounds) in zip(axes, PANELS):
        for j, s in enumerate(scheds):
            mean = np.array([res[n][s][key]["mean"] for n in noises], float)
            ci = np.array([np.nan if res[n][s][key]["ci95"] is None else res[n][s][key]["ci95"]
                           for n in noises], float)
            xs = x + (j - (len(scheds) - 1) / 2) * width
            if bounds is None:
                ax.errorbar(xs, mean, yerr=clipped_yerr(mean, ci), fmt="o", ms=6, capsize=3,
                            label=s, color=COLOURS.get(s))
            else:
                ax.bar(xs, mean, width, yerr=clipped_yerr(mean, ci, *bounds), capsize=3,
                       label=s, color=COLOURS.get(s))
        ax.set_xticks(x, noises)
        ax.set_xlabel("perception noise level")
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        if bounds is not None:
            ax.set_ylim(bottom=bounds[0])   # bars start at 0
    axes[0].legend(fontsize=8)
    cfg = summary["config"]
    fig.suptitle(f"Gaze scheduling (Fig. 3B): {cfg['perception']} perception, "
                 f"{len(cfg['seeds'])} seeds x {cfg['episodes']} episodes; mean and 95% CI "
                 "over episodes (cut to the quantity's range)", fontsize=10)
    save(fig, path)


def _tile(t: int, ps, scale: int = 2) -> np.ndarray:
    """One annotated view: step and fixated module, the routine's estimate (both on dark
    strips above the image), its detections and the gaze cross (on the image)."""
    img = annotate(ps.image, {ps.fixated: ps.measurement}, scale=scale)
    h, w = img.shape[:2]
    top = h - ps.image.shape[0] * scale   # annotate's text strip
    cv2.drawMarker(img, (w // 2, top + (h - top) // 2), (255, 255, 0), cv2.MARKER_CROSS, 14, 1)
    bar = np.full((22, w, 3), 30, np.uint8)
    loss = ps.losses.get(ps.fixated)
    text = f"t={t}  look: {ps.fixated}" + (f"  loss {loss:.2f}" if loss is not None else "")
    cv2.putText(bar, text, (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return np.vstack([bar, img])


def fixation_sheet(ev, cfg, path, *, columns: int = 4) -> None:
    """Contact sheet of the egocentric views at successive fixations (rendered run,
    uncertainty gaze, seed cfg.seeds[0], episode 0, the first noise level)."""
    gaze = "uncertainty" if "uncertainty" in cfg.schedulers else cfg.schedulers[0]
    tiles = []
    ev.episode(cfg.seeds[0], 0, gaze, cfg.noise[0], mode="rendered", n_steps=cfg.fixation_frames,
               on_step=lambda record: tiles.append(_tile(record.t, record.perception)))
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[i:i + columns]) for i in range(0, len(tiles), columns)]
    sheet = np.vstack(rows)
    ok, png = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    if not ok:
        raise OSError(f"{path}: PNG encoding failed")
    wio.write_bytes(path, png.tobytes())

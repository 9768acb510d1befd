"""Figures of ``walter eval-gaze``: Fig. 3B bars, the beliefs per module and the fixation
contact sheet."""
from __future__ import annotations

import cv2
import numpy as np

from modules.constants import MODULES
from modules.perception.gaze import TRUTH_GAZE_NAMES
from modules.vision import annotate
from tools.experiments import io as wio
from tools.experiments.eval_gaze import PAIR_LETTERS, pair_key, paired_columns
from tools.figures.common import clipped_yerr, plt, save

COLOURS = {"uncertainty": "#1f77b4", "round-robin": "#ff7f0e", "random": "#7f7f7f",
           "clairvoyant": "#2ca02c", "walkway-only": "#9467bd"}
HATCHES = {"clairvoyant": "//", "round-robin": "\\\\"}
"""Hatching of a paired-difference bar by its reference (U - x bars are plain)."""
PANELS = (("reward_per_step", "reward per step", None),
          ("litter_per_episode", "litter / episode", (0.0, None)),
          ("obstacle_hits_per_episode", "obstacles hit / episode", (0.0, None)),
          ("on_walkway_fraction", "fraction of steps on walkway", (0.0, 1.0)))
"""(metric, title, range of the quantity or None). Bounded ones are bars from 0 with the
CIs cut to the range; reward per step (no natural 0 in view) is dots with whiskers on a
zoomed axis, where a bar's length would mislead."""


def fig3b(summary: dict, path) -> None:
    """Levels of the swept knob x schedulers with 95% CIs, one panel per metric (see
    PANELS), and the paired differences U - x, C - x and RR - x (pooled bars, per-policy
    dots)."""
    res = summary["results"]
    noises = list(res)
    scheds = list(res[noises[0]])
    fig, axes = plt.subplots(1, len(PANELS) + 1, figsize=(3.6 * (len(PANELS) + 1), 3.6),
                             layout="constrained")
    width = 0.8 / len(scheds)
    x = np.arange(len(noises))
    for ax, (key, title, bounds) in zip(axes[:-1], PANELS):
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
        ax.set_xlabel(XLABEL.get(summary.get("swept"), "level"))
        ax.set_title(title, fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        if bounds is not None:
            ax.set_ylim(bottom=bounds[0])   # bars start at 0
    axes[0].legend(fontsize=8)
    _paired_panel(axes[-1], summary)
    cfg = summary["config"]
    n_pol = len(summary.get("policies", [None]))
    fig.suptitle(f"Gaze scheduling (Fig. 3B): {cfg['perception']} perception, {n_pol} "
                 f"polic{'y' if n_pol == 1 else 'ies'} x {len(cfg['seeds'])} seeds x "
                 f"{cfg['episodes']} episode{'' if cfg['episodes'] == 1 else 's'}; mean and 95% CI "
                 "over episodes (cut to the "
                 f"quantity's range)\nuncertainty = Eq. 11 {_eq11_terms(cfg)}", fontsize=10)
    save(fig, path)


def _eq11_terms(cfg: dict) -> str:
    """How the run's Eq. 11 priced its looks (older gaze.json files lack the keys)."""
    h, k = cfg.get("gaze_horizon", 1), cfg.get("min_visits")
    terms = ["one step ahead (the paper's)" if h == 1 else f"over a {h}-step horizon"]
    if h > 1 and cfg.get("gaze_price", "loss") == "gain":
        terms[0] = f"as the loss a look avoids over a {h}-step horizon"
    if k:
        terms.append(f"pairs tried >= {k} times")
    return ", ".join(terms)


XLABEL = {"growth": "growth of unattended uncertainty", "noise": "foveal measurement noise"}


def beliefs(summary: dict, path) -> None:
    """What each scheduler's walker believed, pooled, per module (columns) and level: the
    share of steps the module was fixated, the mean bin distance of the belief state it
    acted on from the true state, and — for sampling schedulers in privileged mode — Eq.
    11's mean loss (solid) beside the clairvoyant's realised loss of the same samples
    (hatched): equal bars mean calibrated beliefs."""
    res = summary["results"]
    levels = list(res)
    scheds = list(res[levels[0]])
    calib = [s for s in scheds if "loss_calibration" in res[levels[0]][s]]
    rows = [("fixation_share", "share of steps fixated"),
            ("state_bins_off", "bins off the true state")] + (
        [("loss_calibration", "loss: Eq. 11 (solid), realised (hatched)")] if calib else [])
    fig, axes = plt.subplots(len(rows), len(MODULES), figsize=(4.0 * len(MODULES),
                                                                 2.8 * len(rows)),
                             layout="constrained", squeeze=False)
    x = np.arange(len(levels))
    for r, (key, label) in enumerate(rows):
        for c, m in enumerate(MODULES):
            ax = axes[r, c]
            if key == "loss_calibration":
                width = 0.8 / (2 * len(calib))
                for j, s in enumerate(calib):
                    for k, (part, hatch) in enumerate((("eq11", None), ("realised", "//"))):
                        dx = x + (2 * j + k - (2 * len(calib) - 1) / 2) * width
                        ax.bar(dx, [res[lv][s][key][m][part] for lv in levels], width,
                               color=COLOURS.get(s), hatch=hatch,
                               edgecolor="k" if hatch else None,
                               label=f"{s}, {'Eq. 11' if part == 'eq11' else 'realised'}")
            else:
                width = 0.8 / len(scheds)
                for j, s in enumerate(scheds):
                    dx = x + (j - (len(scheds) - 1) / 2) * width
                    ax.bar(dx, [res[lv][s][key][m] for lv in levels], width,
                           color=COLOURS.get(s), label=s)
            ax.set_xticks(x, levels)
            ax.grid(axis="y", alpha=0.3)
            if r == 0:
                ax.set_title(m, fontsize=11)
            if c == 0:
                ax.set_ylabel(label, fontsize=9)
            if r == len(rows) - 1:
                ax.set_xlabel(XLABEL.get(summary.get("swept"), "level"))
    for r in {0, len(rows) - 1}:   # beside the right-hand panels, off the bars
        axes[r, -1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    fig.suptitle(f"What the walker believed ({summary['config']['perception']} perception, "
                 "pooled over policies and scenes)", fontsize=10)
    save(fig, path)


def _paired_panel(ax, summary: dict) -> None:
    """Paired differences of reward per step per level (``paired_columns``: U - x, C - x
    when the clairvoyant ran, RR - x): pooled mean with 95% CI (bars coloured by x,
    hatched by the reference), each policy's mean (dots)."""
    res = summary["results"]
    levels = list(res)
    pairs = paired_columns(res[levels[0]])
    x = np.arange(len(levels))
    width = 0.8 / max(len(pairs), 1)
    per_policy = summary.get("per_policy", {})
    for j, (ref, s) in enumerate(pairs):
        key = pair_key(ref)
        dx = x + (j - (len(pairs) - 1) / 2) * width
        mean = [res[lv][s][key]["mean"] for lv in levels]
        ci = [np.nan_to_num(res[lv][s][key]["ci95"]) for lv in levels]
        hatch = HATCHES.get(ref)
        ax.bar(dx, mean, width, yerr=ci, capsize=3, color=COLOURS.get(s), alpha=0.8,
               hatch=hatch, edgecolor="k" if hatch else None,
               label=f"{PAIR_LETTERS[ref]} - {s}")
        if len(per_policy) > 1:
            for block in per_policy.values():
                ax.plot(dx, [block[lv][s][key]["mean"] for lv in levels], "k.", ms=4)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xticks(x, levels)
    ax.set_xlabel(XLABEL.get(summary.get("swept"), "level"))
    ax.set_title("paired difference, reward per step", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    if pairs:
        ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.2))  # below
    else:   # one scheduler: nothing to pair (not an empty plot that looks like a bug)
        ax.set_yticks([])
        ax.text(0.5, 0.5, "one scheduler ran: no pairs\n(--schedulers with two or more)",
                ha="center", va="center", transform=ax.transAxes, fontsize=9)


def _tile(t: int, ps, scale: int = 2, fovea_px: float | None = None) -> np.ndarray:
    """One annotated view: step and fixated module, the routine's estimate (both on dark
    strips above the image), its detections, the gaze cross and the foveal window (on the
    image)."""
    img = annotate(ps.image, {ps.fixated: ps.measurement}, scale=scale)
    h, w = img.shape[:2]
    top = h - ps.image.shape[0] * scale   # annotate's text strip
    centre = (w // 2, top + (h - top) // 2)
    cv2.drawMarker(img, centre, (255, 255, 0), cv2.MARKER_CROSS, 14, 1)
    if fovea_px is not None and ps.fixated != "walkway":  # the walkway routine uses the frame
        cv2.circle(img, centre, int(round(fovea_px * scale)), (255, 255, 0), 1, cv2.LINE_AA)
    bar = np.full((22, w, 3), 30, np.uint8)
    loss = ps.losses.get(ps.fixated)
    text = (f"t={t} {ps.fixated}{' search' if ps.searched else ''}"
            + (f" loss {loss:.2f}" if loss is not None else "") + f" {ps.outcome or ''}")
    cv2.putText(bar, text, (4, 15), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
    return np.vstack([bar, img])


def fixation_sheet(ev, cfg, path, *, columns: int = 4) -> None:
    """Contact sheet of the egocentric views at successive fixations (rendered run,
    uncertainty gaze, seed cfg.seeds[0], episode 0, the first level); the circle is the
    foveal window (PerceptionConfig.fovea_deg) around the line of sight."""
    from modules.perception import PerceptionConfig  # noqa: PLC0415

    rendered = [g for g in cfg.schedulers if g not in TRUTH_GAZE_NAMES] or ["uncertainty"]
    gaze = "uncertainty" if "uncertainty" in rendered else rendered[0]
    _, noise, growth = cfg.levels()[0]
    fovea = np.deg2rad(PerceptionConfig().fovea_deg)
    tiles = []

    def add(record) -> None:
        fx = (record.frame[1] if record.frame else ev.runner.world.ego.intrinsics())["fx"]
        tiles.append(_tile(record.t, record.perception, fovea_px=fx * np.tan(fovea)))
    ev.episode(cfg.seeds[0], 0, gaze, noise, growth, mode="rendered",
               n_steps=cfg.fixation_frames, on_step=add)
    while len(tiles) % columns:
        tiles.append(np.zeros_like(tiles[0]))
    rows = [np.hstack(tiles[i:i + columns]) for i in range(0, len(tiles), columns)]
    sheet = np.vstack(rows)
    ok, png = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    if not ok:
        raise OSError(f"{path}: PNG encoding failed")
    wio.write_bytes(path, png.tobytes())

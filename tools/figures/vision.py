"""Figures of ``walter eval-vision``: errors.png (estimate vs truth) and frames.png
(annotated frames)."""
from __future__ import annotations

import io

import numpy as np

from tools.experiments import io as wio
from tools.experiments.eval_vision import FOV_HALF_DEG, NEAR_M, OBJECTS

_STRIP_PX = 40
"""Height of the black strip under each annotated frame holding the truth text."""


def _png(image: np.ndarray) -> bytes:
    import cv2  # noqa: PLC0415

    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image[..., ::-1]))
    if not ok:
        raise OSError("PNG encoding failed")
    return buf.tobytes()


def _truth_text(truth: dict) -> list[str]:
    def obj(k):
        d, a = truth[k]
        return f"{k[:3]} {d:.1f}m {np.rad2deg(a):+.0f}d" if np.isfinite(d) else f"{k[:3]} none"
    off, hd = truth["walkway"]
    walk = f"walk off {off:+.2f}m hd {np.rad2deg(hd):+.0f}d" if np.isfinite(off) else "walk none"
    return [f"true {obj('litter')}  {obj('obstacle')}", f"true {walk}"]


def frames_sheet(items: list[tuple], *, cols: int = 4) -> np.ndarray:
    """Contact sheet (uint8 RGB) of annotated frames, each with its truth and tag below."""
    import cv2  # noqa: PLC0415

    from modules.vision import annotate, contact_sheet  # noqa: PLC0415

    tiles = []
    for rgb, ms, truth, tag in items:
        img = annotate(rgb, ms, scale=3)
        strip = np.zeros((_STRIP_PX, img.shape[1], 3), np.uint8)
        for j, text in enumerate([tag, *_truth_text(truth)]):
            colour = (255, 90, 90) if text.startswith("WORST") else (235, 235, 235)
            cv2.putText(strip, text, (3, 11 + 12 * j), cv2.FONT_HERSHEY_SIMPLEX, 0.35,
                        colour, 1, cv2.LINE_AA)
        tile = np.concatenate([img, strip], axis=0)
        tile[:, -1] = tile[-1, :] = 60  # thin grey separators
        tiles.append(tile)
    return contact_sheet(tiles, cols=min(cols, len(tiles)))


def _scatter(ax, truth, est, seen, sel, unit: str, title: str, *, log: bool = False,
             sel_label: str = f"in FOV, < {NEAR_M:g} m") -> None:
    """Estimate vs truth of one quantity; sel (N,) bool points in colour, misses as ticks."""
    ok = seen & np.isfinite(truth)
    if (ok & ~sel).any():
        ax.scatter(truth[ok & ~sel], est[ok & ~sel], s=5, c="0.6", alpha=0.6, lw=0, label="other")
    ax.scatter(truth[ok & sel], est[ok & sel], s=5, c="tab:blue", alpha=0.7, lw=0,
               label=sel_label)
    present = np.isfinite(truth)
    if ok.any():
        lo, hi = np.nanmin(np.r_[truth[ok], est[ok]]), np.nanmax(np.r_[truth[ok], est[ok]])
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.6)
    if log:
        from matplotlib import ticker  # noqa: PLC0415

        ax.set_xscale("log")
        ax.set_yscale("log")
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
            axis.set_major_formatter(ticker.FormatStrFormatter("%g"))
            axis.set_minor_formatter(ticker.NullFormatter())
    miss = present & ~seen
    if miss.any():  # misses as ticks along the bottom
        ax.plot(truth[miss], np.full(miss.sum(), ax.get_ylim()[0]), "r|", ms=8, label="missed")
    ax.set_xlabel(f"truth ({unit})")
    ax.set_ylabel(f"estimate ({unit})")
    ax.set_title(f"{title}  (n={int(present.sum())}, missed {int(miss.sum())})", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", markerscale=2)


def errors_figure(rec, path, *, title: str = "") -> None:
    """2 x 3 scatter of estimate vs truth: objects distance / angle, walkway offset / heading."""
    from tools.figures import common as figures  # noqa: PLC0415  (sets the Agg backend)

    plt = figures.plt
    fig, axes = plt.subplots(2, 3, figsize=(14, 8.5))
    for col, k in enumerate(OBJECTS):
        t, e, seen = rec.truth[k], rec.est[k], rec.seen[k]
        with np.errstate(invalid="ignore"):
            sel = (t[:, 0] < NEAR_M) & (np.abs(t[:, 1]) < np.deg2rad(FOV_HALF_DEG))
        _scatter(axes[0, col], t[:, 0], e[:, 0], seen, sel, "m", f"{k} distance", log=True)
        _scatter(axes[1, col], np.rad2deg(t[:, 1]), np.rad2deg(e[:, 1]), seen, sel, "deg",
                 f"{k} angle")
    t, e, seen = rec.truth["walkway"], rec.est["walkway"], rec.seen["walkway"]
    allsel = np.ones(len(t), bool)
    _scatter(axes[0, 2], t[:, 0], e[:, 0], seen, allsel, "m", "walkway offset",
             sel_label="walkway visible")
    _scatter(axes[1, 2], np.rad2deg(t[:, 1]), np.rad2deg(e[:, 1]), seen, allsel, "deg",
             "walkway heading", sel_label="walkway visible")
    fig.suptitle(f"visual routines: estimate vs ground truth — {title}", fontsize=10)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    wio.write_bytes(path, buf.getvalue())


def frames_png(items: list[tuple], path) -> None:
    """frames.png: the contact sheet of annotated frames, written atomically."""
    wio.write_bytes(path, _png(frames_sheet(items)))

"""Matplotlib figures, written atomically as PNG."""
from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from tools.experiments import io as wio  # noqa: E402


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

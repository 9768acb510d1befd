"""Small statistics helpers for summaries over seeds."""
from __future__ import annotations

import numpy as np


def mean_ci95(values) -> dict[str, float]:
    """Mean and half-width of the 95% Student-t confidence interval over ``values``."""
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"mean": float("nan"), "ci95": float("nan")}
    if x.size == 1:
        return {"mean": float(x[0]), "ci95": float("nan")}
    from scipy import stats  # noqa: PLC0415 (scipy.stats costs ~1 s to import)

    half = stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / np.sqrt(x.size)
    return {"mean": float(x.mean()), "ci95": float(half)}


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average along the last axis (shorter windows at the start)."""
    x = np.asarray(x, float)
    window = max(1, int(window))
    c = np.cumsum(x, axis=-1)
    out = c.copy()
    out[..., window:] = c[..., window:] - c[..., :-window]
    n = np.minimum(np.arange(1, x.shape[-1] + 1), window)
    return out / n

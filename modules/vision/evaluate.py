"""Accuracy of the visual routines against ground truth (pure numpy; JSON-ready dicts).

For each routine: n (frames whose truth is present), n_absent (truth absent: nothing
to see), detection_rate (seen / n), false_positive_rate (seen / n_absent),
bin_exact and bin_within_1 (fraction of the n frames whose estimated state equals /
is within one bin in BOTH dimensions of the true state; a miss counts as wrong; the
walkway heading bins are circular), and median / 90th-percentile absolute errors over
the detected frames: objects angle_error_deg_*, distance_error_m_*,
distance_error_rel_* (|d_est - d| / d); walkway offset_error_m_*, heading_error_deg_*
(wrapped). With standard deviations given (evaluate() takes them from the
covariances) also the covariance consistency <error>_z_median = median |error| / sigma
(about 0.67 when the covariance is calibrated, smaller when it is conservative). The
same, without the nested level, per band under "bands": objects by true distance,
walkway by |true offset|. Empty sets give None.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from modules import discretize as dz
from modules.frames import wrap_angle
from modules.perception.measurement import Measurement

OBJECT_BANDS_M = ((0.0, 2.0), (2.0, 5.0), (5.0, 10.0), (10.0, 20.0), (20.0, np.inf))
"""Distance bands (metres, [lo, hi)) of the object routines."""
WALKWAY_BANDS_M = ((0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, np.inf))
"""|offset| bands (metres, [lo, hi)) of the walkway routine."""


def _band_name(lo: float, hi: float) -> str:
    return f"{lo:g}-{hi:g}m" if np.isfinite(hi) else f"{lo:g}m+"


def _stat(x: np.ndarray, q: float):
    return float(np.percentile(x, q)) if len(x) else None


def _states(kind: str, v: np.ndarray, object_bins, walkway_bins):
    """(first_bin, second_bin) arrays of measurement values (N, 2), all finite."""
    if kind == "walkway":
        return dz.offset_bin(v[:, 0], walkway_bins), dz.heading_bin(v[:, 1], walkway_bins)
    return dz.distance_bin(v[:, 0], object_bins), dz.angle_bin(v[:, 1], object_bins)


def _metrics(kind, est, seen, truth, object_bins, walkway_bins, sigma=None) -> dict:
    """Metrics of N frames whose truth (N, 2) is present; est (N, 2), seen (N,) bool;
    sigma: optional (N, 2) standard deviations of est."""
    n = len(truth)
    out: dict = {"n": n, "detection_rate": float(seen.mean()) if n else None}
    e, t = est[seen], truth[seen]
    if n:
        b_est = _states(kind, e, object_bins, walkway_bins)
        b_true = _states(kind, t, object_bins, walkway_bins)
        d0 = np.abs(b_est[0] - b_true[0])
        d1 = np.abs(b_est[1] - b_true[1])
        if kind == "walkway":
            d1 = np.minimum(d1, walkway_bins.n_bins - d1)
        out["bin_exact"] = float(((d0 == 0) & (d1 == 0)).sum() / n)
        out["bin_within_1"] = float(((d0 <= 1) & (d1 <= 1)).sum() / n)
    else:
        out["bin_exact"] = out["bin_within_1"] = None
    if kind == "walkway":
        errs = {"offset_error_m": np.abs(e[:, 0] - t[:, 0]),
                "heading_error_deg": np.rad2deg(np.abs(wrap_angle(e[:, 1] - t[:, 1])))}
    else:
        errs = {"angle_error_deg": np.rad2deg(np.abs(wrap_angle(e[:, 1] - t[:, 1]))),
                "distance_error_m": np.abs(e[:, 0] - t[:, 0]),
                "distance_error_rel": np.abs(e[:, 0] - t[:, 0]) / np.maximum(t[:, 0], 1e-9)}
    for name, x in errs.items():
        out[f"{name}_median"] = _stat(x, 50)
        out[f"{name}_p90"] = _stat(x, 90)
    if sigma is not None:
        raw = np.abs(e - t)
        raw[:, 1] = np.abs(wrap_angle(e[:, 1] - t[:, 1]))
        z = raw / sigma[seen]
        names = ("offset", "heading") if kind == "walkway" else ("distance", "angle")
        for k, name in enumerate(names):
            out[f"{name}_z_median"] = _stat(z[:, k], 50)
    return out


def evaluate_arrays(kind: str, est: np.ndarray, seen: np.ndarray, truth: np.ndarray, *,
                    sigma: np.ndarray | None = None,
                    object_bins: dz.ObjectBinsConfig = dz.ObjectBinsConfig(),
                    walkway_bins: dz.WalkwayBinsConfig = dz.WalkwayBinsConfig()) -> dict:
    """Metrics of one routine. kind "walkway" or an object routine ("litter", "obstacle").

    est: (N, 2) estimated values (ignored where not seen); seen: (N,) bool;
    truth: (N, 2) true values, a row of NaN where there is nothing to see;
    sigma: optional (N, 2) standard deviations of est (adds the *_z_median keys).
    """
    est, truth = np.asarray(est, float).reshape(-1, 2), np.asarray(truth, float).reshape(-1, 2)
    seen = np.asarray(seen, bool).reshape(-1)
    if not len(est) == len(seen) == len(truth):
        raise ValueError(f"lengths est={len(est)}, seen={len(seen)}, truth={len(truth)}: must match")
    if np.isnan(est[seen]).any():
        raise ValueError("est has NaN rows marked seen")
    present = ~np.isnan(truth).any(axis=1)
    sig = None if sigma is None else np.asarray(sigma, float).reshape(-1, 2)[present]
    out = _metrics(kind, est[present], seen[present], truth[present], object_bins,
                   walkway_bins, sig)
    n_absent = int((~present).sum())
    out["n_absent"] = n_absent
    out["false_positive_rate"] = float(seen[~present].mean()) if n_absent else None
    key = np.abs(truth[present, 0])
    bands = WALKWAY_BANDS_M if kind == "walkway" else OBJECT_BANDS_M
    out["bands"] = {}
    for lo, hi in bands:
        sel = (key >= lo) & (key < hi)
        out["bands"][_band_name(lo, hi)] = _metrics(
            kind, est[present][sel], seen[present][sel], truth[present][sel],
            object_bins, walkway_bins, None if sig is None else sig[sel])
    return out


def evaluate(estimates: Mapping[str, Sequence[Measurement]], truths: Mapping[str, np.ndarray],
             **bins) -> dict:
    """Metrics per routine name: {name: evaluate_arrays(...)} for each name in truths.

    estimates[name]: N Measurements; truths[name]: (N, 2) true values, NaN rows where
    nothing is to be seen. bins: optional object_bins= / walkway_bins= configs.
    """
    out = {}
    for name, truth in truths.items():
        ms = estimates[name]
        est = np.array([m.value if m.seen else (0.0, 0.0) for m in ms], float).reshape(-1, 2)
        seen = np.array([m.seen for m in ms], bool)
        sigma = np.array([np.sqrt(np.diag(m.covariance)) if m.seen else (1.0, 1.0)
                          for m in ms], float).reshape(-1, 2)
        out[name] = evaluate_arrays("walkway" if name == "walkway" else name, est, seen,
                                    truth, sigma=sigma, **bins)
    return out

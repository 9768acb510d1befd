"""``scenes.layout.generate_layout``, drawn in one vectorised pass: the same layout, faster.

The reference places objects one rejection-sampling attempt at a time (two uniform draws
and a ``point_at`` per attempt, ~30 ms for the paper's ~75 objects). Here the attempts'
uniforms are drawn as one block, all candidate points come from one vectorised
``point_at``, and the greedy acceptance (keep a candidate unless it is closer than
``min_separation_m`` to one kept before it) runs on a precomputed distance matrix. The
generator then advances by exactly the attempts used, so the draws after the placement
(the litter / obstacle split) and the layout are bit-identical to the reference
(tests/scenes/test_fastlayout.py); if the block runs out before every object is placed,
the reference runs from the same state (and raises its error when placement fails).
"""
from __future__ import annotations

import numpy as np

from modules.frames import wrap_angle
from scenes import layout as layout_lib


def _accept(candidates: np.ndarray, n: int, min_separation_m: float) -> list[int] | None:
    """Indices of the candidates the reference's rejection loop keeps, in order, or None
    if fewer than n are kept. Distances as the reference computes them (norm of the
    difference: sqrt of the summed squares)."""
    diff = candidates[None, :, :] - candidates[:, None, :]
    close = np.sqrt((diff * diff).sum(axis=2)) < min_separation_m
    kept: list[int] = []
    for i in range(len(candidates)):
        if not kept or not close[i, kept].any():
            kept.append(i)
            if len(kept) == n:
                return kept
    return None


def generate_layout(cfg: layout_lib.LayoutConfig, rng: np.random.Generator
                    ) -> layout_lib.Layout:
    """The layout ``scenes.layout.generate_layout(cfg, rng)`` draws; leaves ``rng`` in the
    same state."""
    before = rng.bit_generator.state
    centerline, curvature = layout_lib.make_walkway(cfg, rng)
    n_litter = int(rng.integers(cfg.litter_count[0], cfg.litter_count[1] + 1))
    n_obstacle = int(rng.integers(cfg.obstacle_count[0], cfg.obstacle_count[1] + 1))
    n = n_litter + n_obstacle
    xy = np.empty((0, 2))
    if n:
        placing = rng.bit_generator.state
        attempts = min(layout_lib.PLACEMENT_ATTEMPTS * n, 2 * n + 40)
        u = rng.random(2 * attempts)
        lo, hi = cfg.start_along_m + cfg.start_clear_m, cfg.length_m - cfg.end_margin_m
        along = lo + (hi - lo) * u[0::2]
        offset = -cfg.band_m + (cfg.band_m - -cfg.band_m) * u[1::2]
        candidates, _ = layout_lib.point_at(centerline, along, offset, curvature)
        kept = _accept(candidates, n, cfg.min_separation_m)
        if kept is None:   # rare: more rejections than drawn — the reference, from the start
            rng.bit_generator.state = before
            return layout_lib.generate_layout(cfg, rng)
        rng.bit_generator.state = placing
        rng.random(2 * (kept[-1] + 1))   # advance past exactly the attempts used
        xy = candidates[kept]
    order = rng.permutation(len(xy))
    start_xy, tangent = layout_lib.point_at(centerline, cfg.start_along_m, cfg.start_offset_m,
                                           curvature)
    return layout_lib.Layout(
        centerline=centerline, width_m=cfg.width_m,
        litter_xy=xy[order[:n_litter]], obstacle_xy=xy[order[n_litter:]],
        object_radius_m=cfg.object_radius_m, start_xy=start_xy[0],
        start_heading=float(wrap_angle(tangent[0] + np.radians(cfg.start_heading_deg))),
        curvature=curvature)

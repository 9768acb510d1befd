"""Agent entities of the Rerun sink: modules, action, rewards, episode metrics.

A mixin of :class:`tools.recording.sink.RerunSink`. Entity paths:

    modules/<name>/active            1 if the module is active this episode, else 0
    modules/<name>/belief/<axis>     Kalman belief mean per state axis (scalars)
    modules/<name>/belief/ellipse    2-sigma covariance ellipse (2-D line strip, x = axis 0)
    modules/<name>/belief/mean       the mean as a 2-D point
    modules/<name>/state_index       discrete state s_i
    modules/<name>/q_values          Q_i(s_i, ·) of the 5 actions (5 series)
    modules/<name>/q_bars            the same as a bar chart, every k-th step
    modules/<name>/r_hat             reward estimate r̂_i(s_i, a) of the current pair
    action/index, action/heading_change_deg
    reward/G                         the global reward (Eq. 12), all learners see
    reward/individual/<name>         true per-module reward: EVALUATION ONLY
    episode/<metric>                 per-episode metrics (``summary.json``)
"""
from __future__ import annotations

from typing import Mapping

import numpy as np
import rerun as rr

BELIEF_AXES: dict[str, tuple[str, str]] = {
    "litter": ("distance_m", "angle_rad"),
    "obstacle": ("distance_m", "angle_rad"),
    "walkway": ("offset_m", "heading_rad"),
}
"""Names of the two belief-state axes per module (others: ``x0``, ``x1``)."""

ACTION_LABELS = ("-15°", "-7.5°", "0°", "+7.5°", "+15°")
"""Legend names of the 5 heading-change actions (index 0..4)."""

EVALUATION_ONLY = "evaluation only: never shown to the learners"


def covariance_ellipse(mean: np.ndarray, cov: np.ndarray, n_sigma: float = 2.0,
                       n_points: int = 17) -> np.ndarray:
    """Closed contour ``(n_points, 2)`` of the ``n_sigma`` ellipse of a 2-D Gaussian."""
    mean = np.asarray(mean, dtype=np.float64)
    cov = np.asarray(cov, dtype=np.float64)
    if mean.shape != (2,) or cov.shape != (2, 2):
        raise ValueError(f"belief_mean {mean.shape} must be (2,) and belief_cov {cov.shape} (2, 2)")
    evals, evecs = np.linalg.eigh(0.5 * (cov + cov.T))
    if evals.min() < -1e-9 * max(1.0, abs(evals.max())):
        raise ValueError(f"belief_cov: must be positive semi-definite, eigenvalues {evals}")
    theta = np.linspace(0.0, 2.0 * np.pi, n_points)
    unit = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    return mean + n_sigma * (unit * np.sqrt(np.clip(evals, 0.0, None))) @ evecs.T


class AgentLogging:
    """Module, action, reward and episode methods of ``RerunSink``."""

    rec: rr.RecordingStream

    def _init_agent(self, *, labels: bool = True) -> None:
        self._named_series: set[str] = set()
        self._styled: set[str] = set()
        if labels:
            self.rec.log("reward/individual", rr.TextDocument(
                f"Per-module true rewards: {EVALUATION_ONLY}."), static=True)

    def _series(self, path: str, value: float | np.ndarray,
                label: str | list[str] | None = None) -> None:
        """A scalar (or (k,) scalars) at the current time, queued in the sink's buffer;
        the legend name(s) are logged once, statically."""
        if path not in self._named_series:
            self.rec.log(path, rr.SeriesLines(names=label or path.rsplit("/", 1)[-1]),
                         static=True)
            self._named_series.add(path)
        self._scalars.add(path, value, self._time)

    def log_module(self, name: str, active: bool, belief_mean: np.ndarray | None = None,
                   belief_cov: np.ndarray | None = None, state_index: int | None = None,
                   q_values: np.ndarray | None = None, r_hat: float | None = None) -> None:
        """One module's state at the current time; inactive modules may pass only ``active``.

        Args:
            name: module name ("litter", "obstacle", "walkway").
            active: whether the module is active this episode.
            belief_mean: (2,) Kalman mean (axes :data:`BELIEF_AXES`); belief_cov: (2, 2).
            state_index: discrete state s_i; q_values: (5,) Q_i(s_i, a) per action;
            r_hat: reward estimate r̂_i(s_i, a) for the current state-action pair.
        """
        base = f"modules/{name}"
        self._series(f"{base}/active", 1.0 if active else 0.0)
        if belief_mean is not None:
            axes = BELIEF_AXES.get(name, ("x0", "x1"))
            mean = np.asarray(belief_mean, dtype=np.float64)
            for axis, value in zip(axes, mean.reshape(-1)[:2]):
                self._series(f"{base}/belief/{axis}", value)
            if belief_cov is not None:
                if base not in self._styled:  # constant style once, statically
                    self.rec.log(f"{base}/belief/ellipse",
                                 rr.LineStrips2D.from_fields(radii=0.01), static=True)
                    self.rec.log(f"{base}/belief/mean",
                                 rr.Points2D.from_fields(radii=0.03), static=True)
                    self._styled.add(base)
                contour = covariance_ellipse(mean, belief_cov).astype(np.float32)
                self.rec.log(f"{base}/belief/ellipse", rr.LineStrips2D.from_fields(strips=[contour]))
                self.rec.log(f"{base}/belief/mean", rr.Points2D.from_fields(positions=mean[None, :2]))
        if state_index is not None:
            self._series(f"{base}/state_index", int(state_index))
        if q_values is not None:
            q = np.asarray(q_values, dtype=np.float64)
            if q.ndim != 1:
                raise ValueError(f"q_values: must be 1-D (n_actions,), got {q.shape}")
            labels = [f"Q {a}" for a in ACTION_LABELS] if len(q) == 5 else [
                f"Q a{i}" for i in range(len(q))]
            self._series(f"{base}/q_values", q, labels)
            # a bar chart costs ~0.4 ms: only on image steps (every k-th)
            step = self._time.get("step")
            if step is None or step % self.image_every == 0:
                self.rec.log(f"{base}/q_bars", rr.BarChart(q))
        if r_hat is not None:
            self._series(f"{base}/r_hat", r_hat, "r̂(s, a)")

    def log_action(self, index: int, heading_change_deg: float) -> None:
        """The chosen action (0..4) and the realised heading change (degrees, + = left)."""
        self._series("action/index", int(index))
        self._series("action/heading_change_deg", heading_change_deg)

    def log_rewards(self, G: float, individual: Mapping[str, float] | None = None) -> None:
        """The global reward G (Eq. 12) and, for evaluation only, the per-module rewards."""
        self._series("reward/G", G, "G (global reward)")
        for name, value in (individual or {}).items():
            self._series(f"reward/individual/{name}", value, f"{name} ({EVALUATION_ONLY})")

    def log_episode(self, episode: int, metrics: Mapping[str, float]) -> None:
        """Per-episode metrics (those of ``summary.json``) at ``episode`` on its timeline."""
        self.set_time(episode=episode)
        for name, value in metrics.items():
            if value is None or not np.isscalar(value) or isinstance(value, str):
                continue
            self._series(f"episode/{name}", float(value))

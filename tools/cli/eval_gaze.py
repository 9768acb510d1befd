"""``walter eval-gaze``: uncertainty vs round-robin vs random gaze (paper Fig. 3B).

The three schedulers run on the same scenes (episode e of seed s replays the same
layout and the same random streams for every scheduler and noise level) with the same
fixed module Q tables (``--policy RUN_DIR``: its checkpoint.npz; otherwise trained
first in DIR/policy with oracle credit on noiseless ground truth). All three modules
are active; the policy acts by softmax (Eq. 9) at ``--tau`` and does not learn.
Outputs: DIR/gaze.json (summaries, and per-episode metrics in "episodes" ordered by
seed, then episode), DIR/fig3b.png, DIR/fixations.png, DIR/run.rrd.
"""
from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path
from typing import Literal

import numpy as np
from tqdm import tqdm

from modules.arbitration import softmax_probs
from modules.constants import MODULES, TRUTH_KEYS
from modules.perception.gaze import GAZE_NAMES
from modules.perception.core import Perception, PerceptionConfig
from tools.experiments import io as wio
from tools.cli.args import add_dataclass_args, dataclass_from_args
from tools.experiments.stats import mean_ci95
from modules.errors import UserError

METRICS = ("reward_per_step", "litter_per_episode", "obstacle_hits_per_episode",
           "on_walkway_fraction")
DEFAULT_OUT = "runs/eval_gaze"


@dataclasses.dataclass(frozen=True, kw_only=True)
class EvalGazeConfig:
    """Options of ``walter eval-gaze``."""
    episodes: int = 10
    """evaluation episodes per seed (each scheduler and noise level plays the same ones)"""
    seeds: tuple[int, ...] = (0, 1, 2)
    """seeds; episode e of seed s is one scene + random streams shared by all schedulers"""
    noise: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0)
    """perception noise levels: multiply the measurement noise (privileged) and the
    efference-copy error (both modes) of modules.perception.core.PerceptionConfig"""
    perception: Literal["privileged", "rendered"] = "privileged"
    """privileged: noisy ground truth (fast); rendered: egocentric images + visual routines"""
    schedulers: tuple[str, ...] = GAZE_NAMES
    """gaze schedulers to compare"""
    scene: str = "default"
    """scene preset name or TOML path"""
    episode_steps: int = 325
    """decision steps per episode"""
    tau: float = 0.05
    """softmax temperature of the fixed policy (Eq. 9)"""
    n_samples: int = 32
    """belief samples per module for the Eq. 11 loss"""
    expectation: Literal["samples", "mean"] = "samples"
    """Eq. 11 Q^E: mean over belief samples (Sprague) or the state of the belief mean"""
    train_episodes: int = 200
    """without --policy: episodes of the oracle-credit training run in DIR/policy"""
    fixation_frames: int = 12
    """egocentric views on the fixations.png contact sheet (a short rendered run)"""

    def __post_init__(self):
        for f in ("episodes", "episode_steps", "n_samples", "train_episodes", "fixation_frames"):
            if int(getattr(self, f)) < 1:
                raise UserError(f"{f}={getattr(self, f)!r}: must be an integer >= 1")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds) or min(self.seeds) < 0:
            raise UserError(f"seeds={self.seeds!r}: must be distinct integers >= 0")
        if not self.noise or not all(math.isfinite(n) and n >= 0 for n in self.noise):
            raise UserError(f"noise={self.noise!r}: must be finite numbers >= 0")
        bad = [s for s in self.schedulers if s not in GAZE_NAMES]
        if bad or not self.schedulers or len(set(self.schedulers)) != len(self.schedulers):
            raise UserError(f"schedulers={self.schedulers!r}: must be distinct names from "
                             f"{', '.join(GAZE_NAMES)}")
        if self.expectation not in ("samples", "mean"):
            raise UserError(f"expectation={self.expectation!r}: must be samples or mean")
        if self.perception not in ("privileged", "rendered"):
            raise UserError(f"perception={self.perception!r}: must be privileged or rendered")
        if not (math.isfinite(self.tau) and self.tau > 0):
            raise UserError(f"tau={self.tau!r}: must be a finite number > 0")


def load_policy(run_dir) -> np.ndarray:
    """Q tables (3, 441, 5) of modules (litter, obstacle, walkway) from RUN_DIR/checkpoint.npz."""
    path = Path(run_dir) / "checkpoint.npz"
    if not path.is_file():
        raise UserError(f"--policy {str(run_dir)!r}: no checkpoint.npz in it (a walter train run)")
    try:
        with np.load(path, allow_pickle=False) as data:
            q = np.array(data["q"], float)
    except (OSError, KeyError, ValueError) as exc:
        raise UserError(f"--policy {str(path)!r}: unreadable checkpoint ({exc})") from None
    if q.shape != (3, 441, 5) or not np.all(np.isfinite(q)):
        raise UserError(f"--policy {str(path)!r}: q has shape {q.shape}, expected finite (3, 441, 5)")
    return q


def train_policy(cfg: EvalGazeConfig, out: Path) -> np.ndarray:
    """Train Q tables with oracle credit into out/policy.

    Privileged and noiseless (``perception="truth"``: discretised ground truth, no gaze),
    alpha 0.2, tau 0.5 -> 0.02: trained under noisy perception with uncertainty gaze the
    walkway module hardly learned (measured: on-walkway 5-9 % after 100 episodes).
    """
    from tools.experiments.train import TrainConfig, train  # noqa: PLC0415

    tcfg = TrainConfig(episodes=cfg.train_episodes, perception="truth", learner="oracle",
                       seed=1000 + cfg.seeds[0], scene=cfg.scene, episode_steps=cfg.episode_steps,
                       alpha=0.2, tau_start=0.5, tau_end=0.02,
                       tau_decay_episodes=max(1.0, cfg.train_episodes / 4), record_every=0)
    train(tcfg, out / "policy")
    return load_policy(out / "policy")


class GazeEvaluator:
    """One environment; plays evaluation episodes with fixed Q tables."""

    def __init__(self, cfg: EvalGazeConfig, q: np.ndarray):
        from scenes import make_env  # noqa: PLC0415
        from scenes.task import TaskConfig  # noqa: PLC0415

        self.cfg, self.q = cfg, {m: q[i] for i, m in enumerate(MODULES)}
        self.env = make_env(cfg.scene, seed=0, task_config=TaskConfig(episode_steps=cfg.episode_steps),
                            active_modules=MODULES)
        av = self.env.task.avatar.config
        self.forward_m = av.speed_m_s * av.step_s
        self.actions_deg = self.env.task.config.actions_deg
        self.ego = None

    def close(self) -> None:
        if self.ego is not None:
            self.ego.close()
        self.env.close()

    def _truth(self) -> dict:
        gt = self.env.task.ground_truth(self.env.physics)
        return {m: np.asarray(gt[k], float) for m, k in TRUTH_KEYS.items()}

    def _start(self, seed: int, episode: int, gaze: str, noise: float, mode: str):
        env_ss, perc_ss, act_ss = np.random.SeedSequence([seed, episode, 7]).spawn(3)
        self.env.random_state.seed(env_ss.generate_state(4))
        self.env.reset()
        pcfg = PerceptionConfig(mode=mode, gaze=gaze, noise=noise, n_samples=self.cfg.n_samples,
                                expectation=self.cfg.expectation)
        p = Perception(pcfg, rng=np.random.default_rng(perc_ss))
        p.reset(MODULES, self._truth())
        render_fn = self._make_render_fn() if mode == "rendered" else None
        return p, render_fn, np.random.default_rng(act_ss)

    def _make_render_fn(self):
        from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415
        from tools.experiments.render import make_render_fn  # noqa: PLC0415

        if self.ego is not None:
            self.ego.close()
        apply_fast_render_settings(self.env.physics.model)
        self.ego = EgoCamera(self.env.physics, self.env.task.avatar, width=128, height=96)
        return make_render_fn(self.env, self.ego)

    def _pose(self):
        av, ph = self.env.task.avatar, self.env.physics
        return av.xy(ph), av.heading_rad(ph)

    def _act(self, states: dict, rng) -> int:
        q_sum = np.sum([self.q[m][states[m]] for m in MODULES], axis=0)
        return int(rng.choice(len(q_sum), p=softmax_probs(q_sum, self.cfg.tau)))

    def episode(self, seed: int, episode: int, gaze: str, noise: float, *, mode: str,
                n_steps: int | None = None, on_fixation=None) -> dict:
        """Play one episode; returns its metrics and fixation counts."""
        p, render_fn, rng = self._start(seed, episode, gaze, noise, mode)
        task = self.env.task
        G, litter, hits, on_walk, fix = 0.0, 0, set(), 0, dict.fromkeys(MODULES, 0)
        steps = n_steps or self.cfg.episode_steps
        for t in range(steps):
            ps = p.step(self.q, truth=self._truth(), render_fn=render_fn, pose_world=self._pose())
            fix[ps.fixated] += 1
            if on_fixation is not None:
                on_fixation(t, ps, p)
            a = self._act(p.states(), rng)
            ts = self.env.step(np.int64(a))
            G += float(ts.reward)
            litter += len(task.last_hits["litter"])
            hits.update(task.last_hits["obstacle"])
            on_walk += task.last_on_walkway
            p.predict_motion(math.radians(self.actions_deg[a]), self.forward_m)
        return {"reward_per_step": G / steps, "litter_per_episode": litter,
                "obstacle_hits_per_episode": len(hits), "on_walkway_fraction": on_walk / steps,
                "fixations": fix, "steps": steps}


def summarise(rows: dict, cfg: EvalGazeConfig) -> dict:
    """gaze.json 'results': results[noise][scheduler] = metrics {mean, ci95} + fixation_share,
    and paired differences of reward_per_step against 'uncertainty' (same scenes)."""
    results = {}
    for noise in cfg.noise:
        block = {}
        for g in cfg.schedulers:
            eps = rows[(noise, g)]
            entry = {k: mean_ci95([e[k] for e in eps]) for k in METRICS}
            total = sum(e["steps"] for e in eps)
            entry["fixation_share"] = {m: sum(e["fixations"][m] for e in eps) / total for m in MODULES}
            entry["n_episodes"] = len(eps)
            if "uncertainty" in cfg.schedulers and g != "uncertainty":
                base = rows[(noise, "uncertainty")]
                entry["uncertainty_minus_this_reward_per_step"] = mean_ci95(
                    [b["reward_per_step"] - e["reward_per_step"] for b, e in zip(base, eps)])
            block[g] = entry
        results[f"{noise:g}"] = block
    return results


def register(sub) -> None:
    parser = sub.add_parser(
        "eval-gaze", help="compare uncertainty / round-robin / random gaze (paper Fig. 3B)",
        description="Runs the gaze schedulers on the same scenes with the same fixed module "
                    "Q tables over seeds, episodes and noise levels; writes gaze.json, "
                    "fig3b.png and fixations.png into --out.")
    add_dataclass_args(parser, EvalGazeConfig)
    parser.add_argument("--policy", metavar="RUN_DIR", default=None,
                        help="a walter train run folder whose checkpoint.npz holds the Q tables "
                             "(default: train one with oracle credit first, in OUT/policy)")
    parser.add_argument("--out", default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})")
    parser.set_defaults(func=run)


def run(args) -> int:
    cfg = dataclass_from_args(EvalGazeConfig, args)
    q = load_policy(args.policy) if args.policy is not None else None
    out = wio.prepare_out_dir(args.out)
    summary = evaluate(cfg, out, q=q, policy=args.policy)
    print(format_table(summary))
    print(f"wrote {out}/: gaze.json fig3b.png fixations.png run.rrd")
    return 0


def evaluate(cfg: EvalGazeConfig, out: Path, *, q: np.ndarray | None = None,
             policy: str | None = None, show_progress: bool = True) -> dict:
    """Run the comparison and write gaze.json, fig3b.png, fixations.png; returns gaze.json."""
    from tools.figures import gaze as gaze_figures  # noqa: PLC0415

    if q is None:
        q, policy = train_policy(cfg, out), str(out / "policy")
    ev = GazeEvaluator(cfg, q)
    rows = {(n, g): [] for n in cfg.noise for g in cfg.schedulers}
    total = len(rows) * len(cfg.seeds) * cfg.episodes
    try:
        with tqdm(total=total, desc="eval-gaze", unit="ep", disable=not show_progress,
                  file=sys.stderr, dynamic_ncols=True) as bar:
            for seed in cfg.seeds:
                for e in range(cfg.episodes):
                    for noise in cfg.noise:
                        for g in cfg.schedulers:
                            rows[(noise, g)].append(ev.episode(seed, e, g, noise, mode=cfg.perception))
                            bar.update(1)
        summary = {"config": dataclasses.asdict(cfg), "policy": policy,
                   "results": summarise(rows, cfg),
                   "episodes": {f"{n:g}": {g: [{k: e[k] for k in METRICS} for e in rows[(n, g)]]
                                           for g in cfg.schedulers} for n in cfg.noise}}
        wio.write_json(out / "gaze.json", summary)
        gaze_figures.fig3b(summary, out / "fig3b.png")
        gaze_figures.fixation_sheet(ev, cfg, out / "fixations.png")
        record(out / "run.rrd", summary)
    finally:
        ev.close()
    return summary


def record(path: Path, summary: dict) -> None:
    """run.rrd: the config and every episode's metrics per noise level and scheduler,
    over the index of the (seed, episode) pair (timeline ``episode``)."""
    from tools.recording.sink import RerunSink  # noqa: PLC0415  (rerun only when recording)

    with RerunSink(path, application_id="walter_eval_gaze", blueprint=None) as sink:
        sink.log_config(summary["config"])
        for noise, block in summary["episodes"].items():
            for g, eps in block.items():
                sink.log_curves(f"gaze/noise_{noise}/{g}", "episode", np.arange(len(eps)),
                                {k: np.array([e[k] for e in eps], float) for k in METRICS})


def format_table(summary: dict) -> str:
    """Reward per step (mean ± ci95) per noise level and scheduler."""
    res = summary["results"]
    scheds = list(next(iter(res.values())))
    lines = ["reward per step (mean ± 95% CI)", f"{'noise':>6}  " + "  ".join(f"{s:>17}" for s in scheds)]
    for noise, block in res.items():
        cells = [f"{block[s]['reward_per_step']['mean']:.4f} ± {block[s]['reward_per_step']['ci95']:.4f}"
                 for s in scheds]
        lines.append(f"{noise:>6}  " + "  ".join(f"{c:>17}" for c in cells))
    return "\n".join(lines)

"""Uncertainty vs round-robin vs random gaze (paper Fig. 3B), run by ``walter eval-gaze``.

The three schedulers run on the same scenes (episode e of seed s replays the same
layout and the same random streams for every scheduler, level and policy) with fixed
module Q tables: one or several independently trained policies (``--policies RUN,...``:
each run's checkpoint.npz; otherwise one trained first in DIR/policy with oracle credit
on noiseless ground truth). All three modules are active; the policy acts by softmax
(Eq. 9) at ``--tau`` and does not learn. Eq. 11 prices the tables with every pair its
module tried fewer than ``--min-visits`` times (``EVAL_MIN_VISITS``) set to the mean of
its state's well-tried pairs (``modules.perception.gaze.learned_tables``: such a Q still
carries its initial draw), and prices each belief as it will be after ``--gaze-horizon``
unattended steps (``EVAL_GAZE_HORIZON``; 1 = the paper's one-step Eq. 11), or, with
``--gaze-price gain``, as the loss a look avoids over those steps (``eq11_gains``);
the walker acts on the raw tables. One perception knob is swept: the growth of
unattended uncertainty (``--growth LIST``, the default) or the foveal measurement noise
(``--noise LIST``); the other takes its single value. ``--schedulers`` may add
``clairvoyant`` (privileged only): Eq. 11 priced with each module's true state, the
exact one-step value of a look that Eq. 11 estimates
(``modules.perception.gaze.ClairvoyantGaze``), and ``walkway-only``: every look to the
walkway, the yardstick of what the object modules' looks are worth.
Outputs: DIR/gaze.json — ``swept``, ``levels``, ``policies``; ``results[level][scheduler]``
pooled over all policies, ``per_policy[run][level][scheduler]`` each one (metrics
{mean, ci95}, fixation_share, state_error_share — per module, the share of steps whose
action was chosen from a belief state other than the true one —, state_bins_off — per
module, the mean bin distance between the two (``modules.discretize.state_bin_distance``) —,
with a sampling scheduler in privileged mode loss_calibration — per module, the mean of
Eq. 11's loss_b and of the clairvoyant's realised loss*_b from the same belief samples
(with ``--gaze-horizon`` H > 1, Eq. 11's are priced H steps on, the realised ones now) —,
and the paired differences of reward per step
``uncertainty_minus_this_reward_per_step``, with clairvoyant also
``clairvoyant_minus_this_reward_per_step``, and ``round-robin_minus_this_reward_per_step``,
over the same (policy, scene) pairs);
per-episode metrics in ``episodes[level][scheduler]`` ordered by policy, seed, episode —,
DIR/fig3b.png, DIR/beliefs.png (per module: fixations, bins off, loss calibration),
DIR/fixations.png, DIR/run.rrd.
"""
from __future__ import annotations

import dataclasses
import math
import sys
import zipfile
from pathlib import Path
from typing import Literal

import numpy as np
from tqdm import tqdm

from modules.arbitration import softmax_probs
from modules.constants import MODULES
from modules.perception import PerceptionConfig
from modules.perception.gaze import (GAZE_NAMES, MODEL_GAZE_NAMES, TRUTH_GAZE_NAMES,
                                     check_price, learned_tables)
from modules.perception.tracking import check_horizon
from tools.experiments import io as wio
from tools.experiments.episode import EpisodeRunner, EpisodeSetup
from tools.experiments.stats import mean_ci95
from modules.errors import UserError

METRICS = ("reward_per_step", "litter_per_episode", "obstacle_hits_per_episode",
           "on_walkway_fraction")
DEFAULT_OUT = "runs/eval_gaze"
EVAL_MIN_VISITS = 500
"""Default ``--min-visits`` of eval-gaze: of 20, 150, 200, 300, 500 and 1000, the value
whose Eq. 11 led round-robin most (mean over growth 1, 2, 4) on validation scenes (seeds
200-203, the three default 1000-episode policies), then measured on fresh scenes
(docs/gaze.md, "Which pairs Eq. 11 may trust"). It is a count for tables of ~1000-episode
runs (325,000 steps): a (state, action) pair is priced once tried 500 times. ``walter
train`` prices the tables it is learning with ``modules.perception.gaze.MIN_VISITS``."""
EVAL_GAZE_HORIZON = 4
"""Default ``--gaze-horizon`` of eval-gaze: of 1 (the paper's one-step Eq. 11), 2, 4 and 8,
the horizon whose Eq. 11 led round-robin most (mean over growth 1, 2, 4) on the validation
scenes of ``EVAL_MIN_VISITS`` at its default, then measured on fresh scenes (docs/gaze.md,
"Eq. 11 over the steps until the next look"). ``--gaze-horizon 1`` is Eq. 11 as published."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class EvalGazeConfig:
    """Options of ``walter eval-gaze``."""
    episodes: int = 10
    """evaluation episodes per seed (each scheduler, level and policy plays the same ones)"""
    seeds: tuple[int, ...] = (0, 1, 2)
    """seeds; episode e of seed s is one scene + random streams shared by all schedulers"""
    growth: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0)
    """growth levels of unattended uncertainty: multiply the efference-copy error (turn,
    stride, sideways step) that makes unfixated beliefs drift
    (modules.perception.core.PerceptionConfig.growth; 1 = the default)"""
    noise: tuple[float, ...] = (1.0,)
    """foveal measurement noise levels: multiply the privileged measurement s.d.s
    (PerceptionConfig.noise); give several to sweep noise instead of growth"""
    perception: Literal["privileged", "rendered"] = "privileged"
    """privileged: noisy ground truth (fast); rendered: egocentric images + visual routines"""
    schedulers: tuple[str, ...] = MODEL_GAZE_NAMES
    """gaze schedulers to compare; add the yardsticks clairvoyant (privileged only: Eq. 11
    priced with each module's true state) or walkway-only (every look to the walkway)"""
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
    gaze_horizon: int = EVAL_GAZE_HORIZON
    """the uncertainty scheduler prices each belief as it will be after this many
    unattended steps (covariance + (H - 1) x the last step's process noise); 1 = the
    paper's one-step Eq. 11 (modules.perception.gaze). The default was chosen on
    validation scenes (docs/gaze.md)"""
    gaze_price: Literal["loss", "gain"] = "loss"
    """what the uncertainty scheduler prices: loss = Eq. 11, each belief's loss at the
    horizon; gain = the loss a look avoids over the --gaze-horizon steps until the next
    look (an extension; needs --expectation samples; modules.perception.gaze)"""
    min_visits: int = EVAL_MIN_VISITS
    """Eq. 11 (and the clairvoyant) price a (state, action) pair its module tried fewer
    than this many times in training as the mean of that state's well-tried actions (a
    rarely tried Q is still partly its initial draw, or a value of the earlier, more
    exploratory policy); 0 = price the raw tables. The walker acts on the raw tables
    either way. The default was chosen on validation scenes (docs/gaze.md)"""
    train_episodes: int = 200
    """without --policy: episodes of the oracle-credit training run in DIR/policy"""
    fixation_frames: int = 12
    """egocentric views on the fixations.png contact sheet (a short rendered run)"""

    def __post_init__(self):
        for f in ("episodes", "episode_steps", "n_samples", "train_episodes", "fixation_frames"):
            if int(getattr(self, f)) < 1:
                raise UserError(f"{f}={getattr(self, f)!r}: must be an integer >= 1")
        if int(self.min_visits) != self.min_visits or self.min_visits < 0:
            raise UserError(f"min_visits={self.min_visits!r}: must be an integer >= 0")
        check_horizon(self.gaze_horizon)
        check_price(self.gaze_price, self.expectation)
        if not self.seeds or len(set(self.seeds)) != len(self.seeds) or min(self.seeds) < 0:
            raise UserError(f"seeds={self.seeds!r}: must be distinct integers >= 0")
        for f in ("noise", "growth"):
            v = getattr(self, f)
            if not v or len(set(v)) != len(v) or not all(math.isfinite(n) and n >= 0 for n in v):
                raise UserError(f"{f}={v!r}: must be distinct finite numbers >= 0")
        if len(self.noise) > 1 and len(self.growth) > 1:
            raise UserError(f"noise={self.noise!r}, growth={self.growth!r}: sweep one of them "
                            "(give the other a single value, e.g. --growth 1)")
        bad = [s for s in self.schedulers if s not in GAZE_NAMES]
        if bad or not self.schedulers or len(set(self.schedulers)) != len(self.schedulers):
            raise UserError(f"schedulers={self.schedulers!r}: must be distinct names from "
                             f"{', '.join(GAZE_NAMES)}")
        if self.expectation not in ("samples", "mean"):
            raise UserError(f"expectation={self.expectation!r}: must be samples or mean")
        truth_read = [s for s in self.schedulers if s in TRUTH_GAZE_NAMES]
        if truth_read and self.perception != "privileged":
            raise UserError(f"schedulers={','.join(self.schedulers)}: {','.join(truth_read)} "
                            "reads the true states, so it needs --perception privileged")
        if self.perception not in ("privileged", "rendered"):
            raise UserError(f"perception={self.perception!r}: must be privileged or rendered")
        if not (math.isfinite(self.tau) and self.tau > 0):
            raise UserError(f"tau={self.tau!r}: must be a finite number > 0")
        if self.fixation_frames > self.episode_steps:
            raise UserError(f"fixation_frames={self.fixation_frames!r}: must be <= "
                            f"episode_steps={self.episode_steps!r} (the views come from one "
                            "episode)")
        if max(self.seeds) > 2**32 - 1:
            raise UserError(f"seeds={self.seeds!r}: must be < 2**32")

    @property
    def swept(self) -> str:
        """The swept knob: noise when several noise levels are given, else growth."""
        return "noise" if len(self.noise) > 1 else "growth"

    def levels(self) -> list[tuple[str, float, float]]:
        """[(label, noise, growth)] of the swept knob's levels (label: the level as %g)."""
        if self.swept == "noise":
            return [(f"{n:g}", n, self.growth[0]) for n in self.noise]
        return [(f"{g:g}", self.noise[0], g) for g in self.growth]


@dataclasses.dataclass(frozen=True)
class PolicyTables:
    """One trained policy: its Q tables and how often each pair was tried."""
    q: np.ndarray
    """(3, 441, 5) module Q tables (litter, obstacle, walkway)"""
    visits: np.ndarray | None = None
    """(3, 441, 5) SARSA updates per pair, or None (unknown: priced raw)"""

    def priced(self, min_visits: int) -> np.ndarray:
        """The tables Eq. 11 prices (``modules.perception.gaze.learned_tables``)."""
        if self.visits is None:
            return self.q
        return learned_tables(self.q, self.visits, min_visits)


def load_policy(run_dir) -> PolicyTables:
    """Q tables and visit counts (3, 441, 5) of modules (litter, obstacle, walkway) from
    RUN_DIR/checkpoint.npz."""
    path = Path(run_dir) / "checkpoint.npz"
    if not path.is_file():
        raise UserError(f"--policy {str(run_dir)!r}: no checkpoint.npz in it (a walter train run)")
    return _load_tables(path)


def load_policies(run_dirs) -> dict[str, PolicyTables]:
    """{run dir: its ``PolicyTables``} of several train runs (distinct folders)."""
    run_dirs = [str(r) for r in run_dirs]
    if not run_dirs or len(set(run_dirs)) != len(run_dirs):
        raise UserError(f"--policies {','.join(run_dirs)!r}: must be distinct run folders")
    return {r: load_policy(r) for r in run_dirs}


def _load_tables(path: Path) -> PolicyTables:
    try:
        with np.load(path, allow_pickle=False) as data:
            q = np.array(data["q"], float)
            visits = np.array(data["visits"], float) if "visits" in data else None
    except ValueError as exc:
        why = ("it holds pickled Python objects, which walter never loads"
               if "allow_pickle" in str(exc) else " ".join(str(exc).split())[:160])
        raise UserError(f"--policy {str(path)!r}: unreadable checkpoint ({why})") from None
    except (OSError, KeyError, EOFError, TypeError, zipfile.BadZipFile) as exc:
        why = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise UserError(f"--policy {str(path)!r}: unreadable checkpoint ({why})") from None
    if q.shape != (3, 441, 5) or not np.all(np.isfinite(q)):
        raise UserError(f"--policy {str(path)!r}: q has shape {q.shape}, expected finite (3, 441, 5)")
    if visits is not None and (visits.shape != q.shape or not np.all(visits >= 0)):
        raise UserError(f"--policy {str(path)!r}: visits has shape {visits.shape}, expected "
                        "(3, 441, 5) counts >= 0")
    return PolicyTables(q, visits)


def train_policy(cfg: EvalGazeConfig, out: Path) -> PolicyTables:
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


class FixedPolicy:
    """Fixed Q tables acting by softmax (Eq. 9) at temperature ``tau``; learns nothing.
    ``priced``: the tables the gaze prices (``gaze_tables``, what perception reads; default q)."""

    def __init__(self, q: np.ndarray, tau: float, priced: np.ndarray | None = None) -> None:
        self.q, self.tau = {m: q[i] for i, m in enumerate(MODULES)}, tau
        priced = q if priced is None else priced
        self.priced = {m: priced[i] for i, m in enumerate(MODULES)}

    def q_tables(self) -> dict[str, np.ndarray]:
        """The Q tables the walker acts on (and a recording shows)."""
        return self.q

    def gaze_tables(self) -> dict[str, np.ndarray]:
        """The tables Eq. 11 prices."""
        return self.priced

    def r_hat_tables(self) -> dict[str, np.ndarray]:
        return {}

    def act(self, states: dict, rng) -> int:
        q_sum = np.sum([self.q[m][states[m]] for m in MODULES], axis=0)
        return int(rng.choice(len(q_sum), p=softmax_probs(q_sum, self.tau)))

    def learn(self, *args) -> None:
        del args


class GazeEvaluator:
    """One environment (``EpisodeRunner``); plays evaluation episodes with fixed Q tables."""

    def __init__(self, cfg: EvalGazeConfig, tables: PolicyTables):
        from scenes.task import TaskConfig  # noqa: PLC0415

        self.cfg = cfg
        self.use(tables)
        self.runner = EpisodeRunner(cfg.scene, TaskConfig(episode_steps=cfg.episode_steps))

    def use(self, tables: PolicyTables) -> None:
        """Evaluate these tables from now on."""
        self.policy = FixedPolicy(tables.q, self.cfg.tau, tables.priced(self.cfg.min_visits))

    def close(self) -> None:
        self.runner.close()

    def setup(self, seed: int, episode: int, gaze: str, noise: float, growth: float = 1.0, *,
              mode: str, n_steps: int | None = None) -> EpisodeSetup:
        """Episode e of seed s: the same scene and random streams for every scheduler,
        level and policy (``SeedSequence([s, e, 7]).spawn(3)`` = env, perception, actions)."""
        env_ss, perc_ss, act_ss = np.random.SeedSequence([seed, episode, 7]).spawn(3)
        pcfg = PerceptionConfig(mode=mode, gaze=gaze, noise=noise, growth=growth,
                                n_samples=self.cfg.n_samples, expectation=self.cfg.expectation,
                                gaze_horizon=self.cfg.gaze_horizon,
                                gaze_price=self.cfg.gaze_price)
        return EpisodeSetup(episode=episode, active=MODULES, env_seed=env_ss.generate_state(4),
                            perception=pcfg, perception_rng=np.random.default_rng(perc_ss),
                            policy_rng=np.random.default_rng(act_ss), steps=n_steps)

    def episode(self, seed: int, episode: int, gaze: str, noise: float, growth: float = 1.0, *,
                mode: str, n_steps: int | None = None, on_step=None) -> dict:
        """Play one episode; returns its metrics and fixation counts."""
        self.runner.on_step = on_step
        try:
            row = self.runner.run_episode(self.setup(seed, episode, gaze, noise, growth,
                                                     mode=mode, n_steps=n_steps), self.policy)
        finally:
            self.runner.on_step = None
        steps = n_steps or self.cfg.episode_steps
        shares = row["fixation_shares"]
        return {"reward_per_step": row["return_G"] / steps,
                "litter_per_episode": row["litter_collected"],
                "obstacle_hits_per_episode": row["obstacles_hit"],
                "on_walkway_fraction": row["on_walkway_fraction"],
                "fixations": {m: round(shares.get(m, 0.0) * steps) for m in MODULES},
                "state_errors": row["state_error_shares"], "bins_off": row["state_bins_off"],
                "gaze_losses": row["gaze_losses"],
                "steps": steps}


PAIR_REFERENCES = ("uncertainty", "clairvoyant", "round-robin")
"""Schedulers ref whose paired differences ref - x (``<ref>_minus_this_reward_per_step``)
are written in x's entry, for the pairs of ``paired_columns`` (round-robin - random is Fig.
3B's second inequality)."""
PAIR_LETTERS = {"uncertainty": "U", "clairvoyant": "C", "round-robin": "RR"}
"""Each reference's letter in printed columns and figure legends (U - x, C - x, RR - x)."""


def pair_key(ref: str) -> str:
    """gaze.json key of the paired difference ref - x in scheduler x's entry."""
    return f"{ref}_minus_this_reward_per_step"


def paired_columns(schedulers) -> list[tuple[str, str]]:
    """(ref, x) of the paired differences worth showing, in order: U - x, then, if the
    clairvoyant ran, C - x, then RR - x, each for the x that are not an earlier reference
    (C - U is -(U - C))."""
    scheds = list(schedulers)
    refs = [r for r in PAIR_REFERENCES if r in scheds]
    return [(ref, x) for i, ref in enumerate(refs) for x in scheds
            if x != ref and x not in refs[:i]]


def _block(rows: dict, cfg: EvalGazeConfig, label: str) -> dict:
    """{scheduler: metrics {mean, ci95}, fixation_share, n_episodes, paired differences}
    of the episodes rows[(label, scheduler)] (the same scenes, in the same order)."""
    block = {}
    for g in cfg.schedulers:
        eps = rows[(label, g)]
        entry = {k: mean_ci95([e[k] for e in eps]) for k in METRICS}
        total = sum(e["steps"] for e in eps)
        entry["fixation_share"] = {m: sum(e["fixations"][m] for e in eps) / total for m in MODULES}
        entry["state_error_share"] = {m: sum(e["state_errors"][m] * e["steps"] for e in eps)
                                      / total for m in MODULES}
        entry["state_bins_off"] = {m: sum(e["bins_off"][m] * e["steps"] for e in eps) / total
                                   for m in MODULES}
        calibration = _loss_calibration(eps)
        if calibration:
            entry["loss_calibration"] = calibration
        entry["n_episodes"] = len(eps)
        for ref in (r for r, x in paired_columns(cfg.schedulers) if x == g):
            base = rows[(label, ref)]
            entry[pair_key(ref)] = mean_ci95(
                [b["reward_per_step"] - e["reward_per_step"] for b, e in zip(base, eps)])
        block[g] = entry
    return block


def _loss_calibration(eps: list[dict]) -> dict:
    """{module: {eq11, realised}}: the mean over steps of Eq. 11's loss_b and of the
    clairvoyant's realised loss*_b from the same belief samples (privileged, sampling
    schedulers; {} otherwise). Equal means: the beliefs price the tables' one-step value of
    a look without bias."""
    out = {}
    for m in MODULES:
        parts = [e["gaze_losses"][m] for e in eps if m in e["gaze_losses"]]
        n = sum(p["steps"] for p in parts)
        if n:
            out[m] = {"eq11": sum(p["eq11_sum"] for p in parts) / n,
                      "realised": sum(p["realised_sum"] for p in parts) / n}
    return out


def summarise(rows: dict, cfg: EvalGazeConfig) -> dict:
    """results[level][scheduler] over the episodes in rows {(level, scheduler): [episode
    metrics]}: metrics {mean, ci95} + fixation_share, and paired differences of
    reward_per_step against 'uncertainty' (same scenes, same policies)."""
    return {label: _block(rows, cfg, label) for label, _, _ in cfg.levels()}


def evaluate(cfg: EvalGazeConfig, out: Path, *, tables: PolicyTables | None = None,
             policy: str | None = None, policies: dict[str, PolicyTables] | None = None,
             show_progress: bool = True) -> dict:
    """Run the comparison and write gaze.json, fig3b.png, beliefs.png, fixations.png;
    returns gaze.json.

    policies: {run name: ``PolicyTables``}, evaluated on the same scenes; or tables (one
    set, named policy); neither: train one first (``train_policy``).
    """
    from tools.figures import gaze as gaze_figures  # noqa: PLC0415

    if policies is None:
        if tables is None:
            tables, policy = train_policy(cfg, out), str(out / "policy")
        policies = {policy or "policy": tables}
    levels = cfg.levels()
    ev = GazeEvaluator(cfg, next(iter(policies.values())))
    rows = {name: {(lab, g): [] for lab, _, _ in levels for g in cfg.schedulers}
            for name in policies}
    total = len(policies) * len(levels) * len(cfg.schedulers) * len(cfg.seeds) * cfg.episodes
    try:
        with tqdm(total=total, desc="eval-gaze", unit="ep", disable=not show_progress,
                  file=sys.stderr, dynamic_ncols=True) as bar:
            for name, run_tables in policies.items():
                ev.use(run_tables)
                for seed in cfg.seeds:
                    for e in range(cfg.episodes):
                        for lab, noise, growth in levels:
                            for g in cfg.schedulers:
                                rows[name][(lab, g)].append(
                                    ev.episode(seed, e, g, noise, growth, mode=cfg.perception))
                                bar.update(1)
        pooled = {k: [e for name in policies for e in rows[name][k]]
                  for k in rows[next(iter(policies))]}
        summary = {"config": dataclasses.asdict(cfg), "swept": cfg.swept,
                   "levels": [lab for lab, _, _ in levels], "policies": list(policies),
                   "policy": policy if len(policies) == 1 else None,
                   "results": summarise(pooled, cfg),
                   "per_policy": {name: summarise(rows[name], cfg) for name in policies},
                   "episodes": {lab: {g: [{"policy": name, **{k: e[k] for k in METRICS}}
                                          for name in policies for e in rows[name][(lab, g)]]
                                      for g in cfg.schedulers} for lab, _, _ in levels}}
        wio.write_json(out / "gaze.json", summary)
        gaze_figures.fig3b(summary, out / "fig3b.png")
        gaze_figures.beliefs(summary, out / "beliefs.png")
        gaze_figures.fixation_sheet(ev, cfg, out / "fixations.png")
        record(out / "run.rrd", summary)
    finally:
        ev.close()
    return summary


def record(path: Path, summary: dict) -> None:
    """run.rrd: the config and every episode's metrics per level of the swept knob and
    scheduler (``gaze/{swept}_{level}/{scheduler}/{metric}``), over the index of the
    (policy, seed, episode) triple (timeline ``episode``)."""
    from tools.recording.sink import RerunSink  # noqa: PLC0415  (rerun only when recording)

    with RerunSink(path, application_id="walter_eval_gaze", blueprint=None) as sink:
        sink.log_config(summary["config"])
        for level, block in summary["episodes"].items():
            for g, eps in block.items():
                sink.log_curves(f"gaze/{summary['swept']}_{level}/{g}", "episode",
                                np.arange(len(eps)),
                                {k: np.array([e[k] for e in eps], float) for k in METRICS})

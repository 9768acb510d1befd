"""The walkway experiment (paper Figs. 8–9): ``TrainConfig`` and ``train(cfg, out_dir)``.

Per episode: draw the active modules (2 or 3 of 3), regenerate the scene
(reseeded per episode; ``tools.experiments.worlds``), then 325 decision steps of
perceive → arbitrate → act → global reward G of the ACTIVE modules → credit → SARSA
(DESIGN.md). Outputs in ``out_dir``: config.json, summary.json, checkpoint.npz, run.rrd,
fig8.png, fig9.png, learning.png. ``train(..., resume=True)`` continues from
checkpoint.npz and ends with exactly the tables of an uninterrupted run.

Before anything is written, the config, the scene spec (templates, object placement) and
the OpenGL backend (rendered perception) are checked, and a resumed run's config.json and
checkpoint are read and checked. The run folder is then locked for the run's lifetime
(``tools.experiments.io.open_run_dir``): a folder that already holds files is refused
unless resumed or forced, and a second writer fails at once.

``train_seeds(cfg, seeds, out_dir)`` runs one agent per seed in lock-step (one episode of
every run per round, vectorised over runs by ``EpisodeRunner.run_episodes``), each in its
own run folder ``out_dir/seed-<s>/`` with exactly what ``train`` writes for that seed; all
the folders are checked before any is opened, and each is opened as above.

    from tools.experiments.train import TrainConfig, train
    summary = train(TrainConfig(episodes=20, perception="privileged"), "runs/demo")
"""
from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Callable, Literal

import numpy as np
from tqdm import tqdm

from modules.agent import AgentConfig, ModularAgent, reward_estimates
from modules.constants import MODULES
from modules.perception import PerceptionConfig
from modules.perception.gaze import MIN_VISITS, SAMPLING_GAZE_NAMES
from modules.perception.tracking import check_horizon
from tools.experiments import io as wio
from tools.experiments import runstate as ts
from modules.agent_batch import AgentBatch
from tools.experiments.episode import EpisodeRunner, EpisodeSetup
from modules.errors import UserError


@dataclasses.dataclass(frozen=True, kw_only=True)
class TrainConfig(AgentConfig):
    """Options of ``walter train``: the agent's learning parameters (``AgentConfig``:
    learner, alpha, gamma, temperature schedule, initial values, episode_steps,
    active_counts) plus the run's."""

    episodes: int = 150
    """episodes to run (the paper: 1000); each has 325 decision steps of 300 ms. The default
    takes ~10 minutes rendered on a free core (~4 s per episode) and ends as the behaviour
    starts to improve (estimates improve from the first episodes)"""
    perception: Literal["rendered", "privileged", "truth"] = "rendered"
    """rendered: pixels, visual routines, trackers, gaze; privileged: noisy ground truth
    measurements, trackers, gaze (fast); truth: noiseless discretised ground truth, no gaze"""
    gaze: Literal["uncertainty", "round-robin", "random"] = "round-robin"
    """gaze scheduler choosing the one module that looks each step while learning:
    round-robin gives every module the same looks; uncertainty (Eq. 11) prices looks
    with the Q tables being learned and starves the modules it does not favour, which
    biases their reward estimates (docs/gaze.md); walter eval-gaze compares the
    schedulers with a trained policy's fixed tables"""
    min_visits: int = MIN_VISITS
    """with --gaze uncertainty: Eq. 11 prices a (state, action) pair its module has tried
    fewer than this many times so far as the mean of that state's tried actions (its Q is
    still mostly the initial draw), the rule of walter eval-gaze --min-visits (whose
    default, 500, is for finished tables); 0 = price the raw tables (runs started before
    2026-12-22 resume so). Acting uses the raw tables"""
    gaze_horizon: int = 1
    """with --gaze uncertainty: Eq. 11 prices each belief as it will be after this many
    unattended steps (covariance + (H - 1) x the last step's process noise); 1 = the
    paper's one-step Eq. 11 (walter eval-gaze defaults to 4, chosen for finished tables;
    docs/gaze.md)"""
    rewards: str = "litter=4,obstacle=1,walkway=0.8"
    """true module rewards: litter per object, obstacle per step without a hit, walkway per step on it"""
    policy: Literal["softmax", "random"] = "softmax"
    """softmax over summed Q (Eq. 9), or uniformly random headings (a baseline; still learns)"""
    seed: int = 0
    """seed of the whole run (scenes, activation, noise, initial tables)"""
    object_field_deg: float = 50.0
    """privileged/truth perception: the nearest litter / obstacle is sought among objects
    at most this many degrees off the heading (50 = the paper's state; 180 = all)"""
    scene: str = "default"
    """scene preset name or TOML path (default = the paper's sidewalk)"""
    checkpoint_every: int = 5
    """write checkpoint.npz every this many episodes (and at the end / on Ctrl-C)"""
    record_every: int = 10
    """log every step (avatar, gaze, modules, images) of every this-many-th episode to run.rrd
    (episode metrics are logged for all; 0 = no step data)"""
    image_every: int = 5
    """in recorded episodes, keep every this-many-th egocentric image"""
    trajectories: bool = False
    """also write trajectories.parquet: per decision step the episode, the active modules,
    their states, the action and the individual rewards — the input of walter irl (schema:
    docs/irl.md); written atomically at the end (whole episodes only)"""

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("episodes", "episode_steps", "checkpoint_every", "image_every"):
            if int(getattr(self, name)) < 1:
                raise UserError(f"{name}={getattr(self, name)!r}: must be an integer >= 1")
        if self.record_every < 0:
            raise UserError(f"record_every={self.record_every!r}: must be >= 0")
        if self.perception not in ("rendered", "privileged", "truth"):
            raise UserError(f"perception={self.perception!r}: must be rendered, privileged "
                             "or truth")
        if self.gaze not in ("uncertainty", "round-robin", "random"):
            raise UserError(f"gaze={self.gaze!r}: must be uncertainty, round-robin or random")
        if isinstance(self.min_visits, bool) or int(self.min_visits) != self.min_visits \
                or self.min_visits < 0:
            raise UserError(f"min_visits={self.min_visits!r}: must be an integer >= 0")
        check_horizon(self.gaze_horizon)
        if not 0 < self.object_field_deg <= 180:
            raise UserError(f"object_field_deg={self.object_field_deg!r}: must be in (0, 180]")
        if self.policy not in ("softmax", "random"):
            raise UserError(f"policy={self.policy!r}: must be softmax or random")
        if not all(1 <= c <= len(MODULES) for c in self.active_counts):
            raise UserError(f"active_counts={self.active_counts!r}: each must be in "
                            f"1..{len(MODULES)} (an episode needs an active module)")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise UserError(f"seed={self.seed!r}: must be an integer >= 0")
        self.reward_values
        self.agent

    @property
    def reward_values(self) -> dict[str, float]:
        return ts.parse_rewards(self.rewards)

    @property
    def task_config(self):
        """The ``scenes.task.TaskConfig`` of this run (episode length, rewards, object field)."""
        from scenes.task import TaskConfig  # noqa: PLC0415  (MuJoCo only when a run starts)

        r = self.reward_values
        return TaskConfig(episode_steps=self.episode_steps, litter_reward=r["litter"],
                          obstacle_reward=r["obstacle"], walkway_reward=r["walkway"],
                          object_field_deg=self.object_field_deg)

    @property
    def agent(self) -> AgentConfig:
        return AgentConfig(**{f.name: getattr(self, f.name) for f in dataclasses.fields(AgentConfig)})


OUTPUTS = ("config.json", "summary.json", ts.CHECKPOINT, "run.rrd", "fig8.png", "fig9.png",
           "learning.png", ".recording", "run.before-resume.rrd", "trajectories.parquet")
"""What a run writes into its folder (``force=True`` removes these first)."""


def _config_dict(cfg: TrainConfig) -> dict:
    return json.loads(wio.dumps(dataclasses.asdict(cfg)))


def _resume_config(out: Path, cfg: TrainConfig | None) -> TrainConfig:
    """The run's config from out/config.json; only ``episodes`` may be changed by ``cfg``."""
    path = out / "config.json"
    where = f"--resume {str(out)!r}: config.json"
    if not path.is_file():
        raise UserError(f"--resume {str(out)!r}: no config.json in it (not a walter train run)")
    data = wio.read_json(path, where)
    if isinstance(data, dict):   # e.g. runs started before --min-visits priced raw tables
        data = ts.with_added_fields(data)
    saved_cfg = ts.config_from_json(TrainConfig, data, where)
    if cfg is None:
        return saved_cfg
    return dataclasses.replace(saved_cfg, episodes=cfg.episodes)


def check_run_inputs(cfg: TrainConfig) -> None:
    """Everything a run needs that the config alone cannot show, checked before any file
    is written: the OpenGL backend (rendered perception; the others ignore MUJOCO_GL),
    the scene spec, its templates and the placement of its objects, and (rendered) that
    the visual routines can tell the scene's colours apart (``UserError``)."""
    from tools.experiments import gl  # noqa: PLC0415
    from scenes.spec import load_spec  # noqa: PLC0415

    if cfg.perception == "rendered":
        gl.require_rendering()
    else:
        gl.without_rendering()
    spec = load_spec(cfg.scene)
    if cfg.perception == "rendered":  # colours the visual routines cannot separate
        from scenes.appearance import vision_config  # noqa: PLC0415

        vision_config(spec)


class _Run:
    """Mutable bookkeeping of one train() call."""

    def __init__(self, cfg: TrainConfig, out: Path, agent: ModularAgent) -> None:
        self.cfg, self.out, self.agent = cfg, out, agent
        self.config = _config_dict(cfg)
        self.rows: list[dict] = []
        self.first_checkpoint: dict | None = None
        self.next_episode = 0

    def checkpoint(self, agent_state: dict | None = None) -> None:
        """Write checkpoint.npz; ``agent_state`` = a snapshot from an episode start (Ctrl-C)."""
        if self.first_checkpoint is None and self.next_episode > 0 and agent_state is None:
            est = reward_estimates(self.agent, self.cfg.reward_values)
            self.first_checkpoint = {"episode": self.next_episode, "normalised_rms_error": {
                m: v["normalised_rms_error"] for m, v in est.items()}}
        ts.save_checkpoint(self.out, config=self.config,
                           agent_state=agent_state or self.agent.state_dict(),
                           next_episode=self.next_episode, rows=self.rows,
                           first_checkpoint=self.first_checkpoint)


def summary_dict(run: _Run, *, complete: bool, elapsed_s: float) -> dict:
    """summary.json content: config, per-episode rows, reward_estimates per module."""
    est = reward_estimates(run.agent, run.cfg.reward_values)
    for m, block in est.items():
        first = (run.first_checkpoint or {}).get("normalised_rms_error", {})
        block["normalised_rms_error_first_checkpoint"] = first.get(m)
        block["first_checkpoint_episode"] = (run.first_checkpoint or {}).get("episode")
    return {"config": run.config, "episodes_done": len(run.rows), "complete": complete,
            "elapsed_s_this_invocation": round(elapsed_s, 2),
            "reward_estimates": est, "episodes": run.rows}


def train(cfg: TrainConfig | None, out_dir, *, resume: bool = False, force: bool = False,
          show_progress: bool = True, on_step: Callable[[int, int], None] | None = None) -> dict:
    """Run (or with ``resume`` continue) the walkway experiment; returns summary.json's dict.

    ``cfg`` None with ``resume``: continue with the saved config. A new run needs an
    absent or empty ``out_dir`` unless ``force`` (its earlier outputs are removed). Bad
    input raises ``UserError`` before anything is written. ``on_step(episode, t)`` is
    called after every decision step (tests use it to interrupt a run). Ctrl-C or SIGTERM
    write checkpoint.npz (state at the start of the interrupted episode), summary.json
    and run.rrd, then re-raise ``KeyboardInterrupt``.
    """
    option = "--resume" if resume else "--out"
    out = wio.check_out_path(out_dir, option=option)
    if resume and force:
        raise UserError("--resume with --force: a resumed run keeps its folder; drop --force")
    if resume:
        cfg = _check_resumable(out, cfg, option)
    elif cfg is None:
        raise UserError("train: cfg is required unless resume=True")
    check_run_inputs(cfg)
    run_dir = wio.open_run_dir(out, option=option, resume=resume, force=force, outputs=OUTPUTS,
                               hint=f"pass --resume {str(out_dir)!r} to continue the run in it, ")
    try:
        run = _start_run(cfg, run_dir.path, resume=resume)
        return _loop([run], resume=resume, show_progress=show_progress, on_step=on_step)[0]
    finally:
        run_dir.close()


def _check_resumable(out: Path, cfg: TrainConfig | None, option: str) -> TrainConfig:
    """Read-only checks of the run to resume in ``out`` (config, checkpoint, recording);
    its config (only ``cfg.episodes`` may change it). Read again once the folder is locked."""
    if not out.is_dir():
        raise UserError(f"{option} {str(out)!r}: no such run folder")
    cfg = _resume_config(out, cfg)
    _restore(cfg, out)
    from tools.recording.train import check_recording  # noqa: PLC0415

    check_recording(out)
    return cfg


def _start_run(cfg: TrainConfig, out: Path, *, resume: bool) -> "_Run":
    """The run in the locked folder ``out``: restored from its checkpoint, or fresh
    (config.json and an episode-0 checkpoint written)."""
    if resume:
        return _restore(cfg, out)
    run = _Run(cfg, out, ModularAgent(cfg.agent, ts.init_generator(cfg.seed)))
    wio.write_json(run.out / "config.json", run.config)
    run.checkpoint()   # episode 0: a run killed before its first checkpoint resumes
    return run


SEED_FOLDER = "seed-{}"
"""The run folder of one seed of a lock-step run, inside ``--out``."""


def seed_folder(out_dir, seed: int) -> Path:
    """The run folder of ``seed`` in a lock-step run: ``out_dir/seed-<seed>``."""
    return Path(out_dir) / SEED_FOLDER.format(int(seed))


def seed_folders(out_dir) -> list[Path]:
    """The seed-<s>/ run folders of a lock-step run in ``out_dir`` (by seed)."""
    found = [p for p in Path(out_dir).glob(SEED_FOLDER.format("*")) if p.is_dir()
             and p.name[len(SEED_FOLDER.format("")):].isdigit()]
    return sorted(found, key=lambda p: int(p.name[len(SEED_FOLDER.format("")):]))


# config fields that may differ between the runs of one lock-step set
_PER_RUN_FIELDS = ("seed", "episodes")


def parse_seeds(text: str | None, *, field: str = "--seeds") -> list[int] | None:
    """The seeds of a lock-step run from ``"0,1,2"`` (None stays None); ``UserError``
    naming ``field`` unless they are distinct integers >= 0."""
    if text is None:
        return None
    try:
        seeds = [int(t) for t in str(text).split(",")]
    except ValueError:
        raise UserError(f"{field} {text!r}: must be comma-separated integers, e.g. 0,1,2") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise UserError(f"{field} {text!r}: must be distinct integers >= 0")
    return seeds


def train_seeds(cfg: TrainConfig | None, seeds, out_dir, *, resume: bool = False,
                force: bool = False, show_progress: bool = True,
                on_step: Callable[[int, int], None] | None = None) -> dict[int, dict]:
    """Independent runs of ``cfg`` for each seed, in lock-step (vectorised over runs in
    privileged / truth perception), each in its own folder ``out_dir/seed-<s>/`` with
    exactly the outputs of ``train(replace(cfg, seed=s), out_dir/seed-<s>)``.

    Every seed folder is checked before any is opened (each as ``train`` checks its
    ``--out``: refused if non-empty unless ``force``) and then locked for the run.
    ``resume``: continue the runs found in ``out_dir/seed-*/`` (``seeds`` None) or the
    given seeds' folders, each from its own checkpoint (only ``cfg.episodes`` may
    change; the runs must share every other option but the seed). Returns {seed:
    summary.json's dict}.
    """
    option = "--resume" if resume else "--out"
    out = wio.check_out_path(out_dir, option=option)
    hint = f"pass --resume {str(out_dir)!r} to continue the runs in it, "
    if resume and force:
        raise UserError("--resume with --force: a resumed run keeps its folder; drop --force")
    if resume:
        if not out.is_dir():
            raise UserError(f"--resume {str(out_dir)!r}: no such folder")
        folders = seed_folders(out) if seeds is None else [seed_folder(out, s) for s in seeds]
        if not folders:
            raise UserError(f"--resume {str(out_dir)!r}: no seed-<s>/ run folders in it")
        cfgs = [_check_resumable(f, cfg, option) for f in folders]
        first = dataclasses.asdict(cfgs[0])
        for f, c in zip(folders[1:], cfgs[1:]):
            other = dataclasses.asdict(c)
            bad = [k for k in first if k not in _PER_RUN_FIELDS and first[k] != other[k]]
            if bad:
                raise UserError(f"--resume {str(out_dir)!r}: {f.name}/config.json has "
                                f"{bad[0]}={other[bad[0]]!r}, {folders[0].name}/ has "
                                f"{first[bad[0]]!r}: lock-step runs must share all options "
                                "but the seed and episodes")
    else:
        if cfg is None:
            raise UserError("train_seeds: cfg is required unless resume=True")
        seeds = [int(s) for s in seeds]
        if not seeds or len(set(seeds)) != len(seeds):
            raise UserError(f"--seeds {','.join(map(str, seeds))!r}: give distinct seeds")
        cfgs = [dataclasses.replace(cfg, seed=s) for s in seeds]
        folders = [seed_folder(out, s) for s in seeds]
        for f in folders:
            wio.check_new_run_dir(f, option=option, force=force, hint=hint)
    check_run_inputs(cfgs[0])
    run_dirs = _open_seed_folders(folders, option=option, resume=resume, force=force,
                                  hint=hint)
    try:
        runs = [_start_run(c, d.path, resume=resume) for c, d in zip(cfgs, run_dirs)]
        summaries = _loop(runs, resume=resume, show_progress=show_progress, on_step=on_step)
    finally:
        for d in run_dirs:
            d.close()
    return {run.cfg.seed: summary for run, summary in zip(runs, summaries)}


def _open_seed_folders(folders: list[Path], **kwargs) -> list:
    """Open and lock every run folder (``wio.open_run_dir``; returned in ``folders``'
    order), or none: the existing folders first (one another run holds fails before
    anything is created), and if one cannot be opened the ones opened are released and
    those this call created removed again (nothing left behind)."""
    opened: dict[Path, object] = {}
    created: list[Path] = []
    absent = [p for p in folders[0].parents if not p.exists()]   # nearest first
    try:
        for f in sorted(folders, key=lambda f: not f.exists()):
            new = not f.exists()
            opened[f] = wio.open_run_dir(f, outputs=OUTPUTS, **kwargs)
            if new:
                created.append(f)
    except BaseException:
        for d in opened.values():
            d.close()
        for f in created:
            wio.remove_path(f / wio.LOCK_NAME)
            f.rmdir()
        for p in absent:
            if p.is_dir() and not any(p.iterdir()):
                p.rmdir()
        raise
    return [opened[f] for f in folders]


def _restore(cfg: TrainConfig, out: Path) -> _Run:
    """The run in ``out`` as its checkpoint left it (``UserError`` if that cannot be)."""
    run = _Run(cfg, out, ModularAgent(cfg.agent, ts.init_generator(cfg.seed)))
    saved = ts.load_checkpoint(out, run.config)
    try:
        run.agent.load_state_dict(saved["agent_state"])
    except ValueError as exc:
        raise UserError(f"{str(out / ts.CHECKPOINT)!r}: corrupt checkpoint ({exc})") from None
    run.rows, run.next_episode = saved["rows"], saved["next_episode"]
    run.first_checkpoint = saved["first_checkpoint"]
    return run


def episode_setup(cfg: TrainConfig, agent: ModularAgent, episode: int) -> EpisodeSetup:
    """Episode ``episode`` of the run: its active modules (drawn and set on the agent) and
    random streams ``SeedSequence([seed, episode]).spawn(3)`` = (env, agent, perception)."""
    env_rng, agent_rng, perc_rng = ts.episode_generators(cfg.seed, episode)
    active = agent.draw_active(agent_rng)
    agent.begin_episode(episode, active)
    env_seed = env_rng.integers(0, 2**32, size=4, dtype=np.uint64).astype(np.uint32)
    return EpisodeSetup(episode=episode, active=agent.active, env_seed=env_seed,
                        perception=PerceptionConfig(mode=cfg.perception, gaze=cfg.gaze,
                                                    gaze_horizon=cfg.gaze_horizon),
                        perception_rng=perc_rng, policy_rng=agent_rng)


def finish_row(row: dict, cfg: TrainConfig, agent: ModularAgent) -> dict:
    """An episode's behaviour row plus τ and the reward-estimate errors after it."""
    row["tau"] = agent.tau
    est = reward_estimates(agent, cfg.reward_values)
    row["normalised_rms_error"] = {m: est[m]["normalised_rms_error"] for m in MODULES}
    row["mean_estimate_on_paid"] = {m: est[m]["mean_estimate_on_paid"] for m in MODULES}
    return row


def _groups(runner: EpisodeRunner, runs: list) -> list[list]:
    """The runs still going, as lock-step batches (one batch unless the world renders)."""
    live = [r for r in runs if r.next_episode < r.cfg.episodes]
    if live and runner.can_batch(live[0].cfg.perception):
        return [live]
    return [[r] for r in live]


def _loop(runs: list[_Run], *, resume: bool, show_progress: bool, on_step) -> list[dict]:
    """Play the runs' remaining episodes, episode by episode in lock-step; write each
    run's checkpoints, rows, summary, recording, trajectories and figures. Returns the
    summaries."""
    from tools.figures import walkway as figs  # noqa: PLC0415
    from tools.experiments.trajectories import train_writer  # noqa: PLC0415
    from tools.recording.train import open_sink  # noqa: PLC0415

    cfg, start = runs[0].cfg, time.perf_counter()
    bar = tqdm(total=sum(r.cfg.episodes for r in runs), initial=sum(r.next_episode for r in runs),
               desc="train", unit="ep", disable=not show_progress, file=sys.stderr,
               dynamic_ncols=True)
    sinks = {id(r): open_sink(r.out, r.config, rows=r.rows) for r in runs}
    writers = {id(r): train_writer(r.out, r.cfg, r.config, resume=resume)
               for r in runs if r.cfg.trajectories}
    runner = EpisodeRunner(cfg.scene, cfg.task_config,
                           on_step=None if on_step is None else
                           (lambda record: on_step(record.episode, record.t)))
    batches: dict[tuple, AgentBatch] = {}
    try:
        with wio.sigterm_as_interrupt():
            while groups := _groups(runner, runs):
                for group in groups:
                    _play_round(runner, group, batches, sinks, writers, bar)
    finally:
        bar.close()
        runner.close()
        summaries = []
        for r in runs:
            summaries.append(summary_dict(r, complete=r.next_episode >= r.cfg.episodes,
                                          elapsed_s=time.perf_counter() - start))
            wio.write_json(r.out / "summary.json", summaries[-1])
            sinks[id(r)].close()
            if id(r) in writers:
                writers[id(r)].close(r.next_episode)
    for r, summary in zip(runs, summaries):
        figs.write_all(r.out, r.agent, summary)
    return summaries


def _play_round(runner, group: list[_Run], batches: dict, sinks: dict, writers: dict,
                bar) -> None:
    """One episode of every run in ``group``, played together."""
    key = tuple(id(r) for r in group)
    if key not in batches:   # a new set of runs (one finished): restack their tables
        batches.clear()
        cfg = group[0].cfg
        priced = cfg.gaze in SAMPLING_GAZE_NAMES and cfg.perception != "truth"   # Eq. 11 runs
        batches[key] = AgentBatch([r.agent for r in group], random_headings=cfg.policy == "random",
                                  gaze_min_visits=cfg.min_visits if priced else 0)
    batch = batches[key]
    snapshots = [r.agent.state_dict() for r in group]
    setups = [episode_setup(r.cfg, r.agent, r.next_episode) for r in group]
    hooks = [writers[id(r)].add if id(r) in writers else None for r in group]
    try:
        rows = runner.run_episodes(setups, batch, sinks=[sinks[id(r)] for r in group],
                                   hooks=hooks)
    except KeyboardInterrupt:
        for r, snapshot in zip(group, snapshots):
            r.checkpoint(snapshot)   # redo this episode on resume
        raise
    batch.write_back()
    for r, row in zip(group, rows):
        row = finish_row(row, r.cfg, r.agent)
        sinks[id(r)].log_episode_row(r.next_episode, row)
        r.rows.append(row)
        r.next_episode += 1
        bar.set_postfix(G=f"{row['return_G']:.0f}", active="+".join(m[0] for m in row["active"]))
        bar.update(1)
        if r.next_episode % r.cfg.checkpoint_every == 0 or r.next_episode >= r.cfg.episodes:
            r.checkpoint()

"""Modular inverse RL runs (``walter irl``): synthetic walkers, the fit, the recovery study.

The world (module models, the walkers' steps) is the fast path's, through
``tools.experiments.irl_world``. Trajectories are read and written by ``tools.experiments.trajectories`` (the schema is
documented there). Silent: progress goes to the ``progress`` callbacks.
"""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from avatar.kinematics import AvatarConfig
from modules.activation import ActivationProtocol, Pool
from modules.constants import MODULES, N_ACTIONS
from modules.errors import UserError
from modules.irl.dp import solve_q
from modules.irl.fit import FitConfig, Objective, bootstrap, fit, normalise
from modules.irl.likelihood import Steps
from tools.experiments import irl_world
from tools.experiments.irl_world import ModelConfig
from tools.experiments.trajectories import CONTINUOUS, Trajectories


# --- synthetic walkers ------------------------------------------------------------------
def parse_module_values(text: str, field: str, lo: float, hi: float, *, hi_open=False) -> dict[str, float]:
    """``"litter=4,obstacle=1,walkway=0.8"`` -> {module: value}; every module must be named,
    each value in [lo, hi] (or [lo, hi) with ``hi_open``). Raises ``UserError``."""
    hint = f"expected {','.join(f'{m}=X' for m in MODULES)}"
    out: dict[str, float] = {}
    for item in (t.strip() for t in str(text).split(",") if t.strip()):
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or name not in MODULES or name in out:
            raise UserError(f"{field}={text!r}: bad item {item!r} (unknown, repeated or without "
                            f"'='); {hint}")
        try:
            number = float(value)
        except ValueError:
            raise UserError(f"{field}={text!r}: {name}={value.strip()!r} is not a number") from None
        if not (math.isfinite(number) and lo <= number and (number < hi if hi_open else number <= hi)):
            raise UserError(f"{field}={text!r}: {name}={number:g} must be in [{lo:g}, {hi:g}"
                            f"{')' if hi_open else ']'}")
        out[name] = number
    if set(out) != set(MODULES):
        raise UserError(f"{field}={text!r}: missing {sorted(set(MODULES) - set(out))}; {hint}")
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class SynthConfig:
    """A synthetic walker: softmax (Eq. 9) over the modules' exact Q for given values."""

    weights: str = "litter=4,obstacle=1,walkway=0.8"
    """each module's reward weight (litter per object, obstacle per step without a hit,
    walkway per step on it); every module named"""
    discounts: str = "litter=0.9,obstacle=0.9,walkway=0.9"
    """each module's discount, in [0, 1)"""
    tau: float = 0.5
    """softmax temperature (Eq. 9)"""
    episodes: int = 200
    """episodes to walk"""
    seed: int = 0
    """seed: episode e draws its scene, active modules and noise from SeedSequence([seed, e])"""
    scene: str = "default"
    """scene preset name or TOML path"""
    episode_steps: int = 325
    """decision steps per episode"""
    active_counts: tuple[int, ...] = (2, 3)
    """numbers of modules switched on per episode, one drawn uniformly (as walter train)"""
    object_field_deg: float = 180.0
    """the nearest litter / obstacle is sought within this angle of the heading"""

    def __post_init__(self) -> None:
        self.weight_values
        self.discount_values
        if not (math.isfinite(self.tau) and self.tau > 0):
            raise UserError(f"tau={self.tau!r}: must be a number > 0")
        for name in ("episodes", "episode_steps"):
            if int(getattr(self, name)) < 1:
                raise UserError(f"{name}={getattr(self, name)!r}: must be an integer >= 1")
        try:
            ActivationProtocol(pools=(Pool(modules=MODULES, counts=self.active_counts),),
                               episode_steps=self.episode_steps)
        except ValueError as exc:
            raise UserError(f"active_counts={self.active_counts!r}: {exc}") from None
        if not 0 < self.object_field_deg <= 180:
            raise UserError(f"object_field_deg={self.object_field_deg!r}: must be in (0, 180]")

    @property
    def weight_values(self) -> dict[str, float]:
        return parse_module_values(self.weights, "weights", -1e6, 1e6)

    @property
    def discount_values(self) -> dict[str, float]:
        return parse_module_values(self.discounts, "discounts", 0.0, 1.0, hi_open=True)


def load_layout_config(scene: str):
    """The ``LayoutConfig`` of a scene preset or TOML path (``UserError`` when bad, or when
    its props cannot be simulated without MuJoCo)."""
    return irl_world.scene_spec(scene).layout


def module_models(scene: str, model_cfg: ModelConfig, progress=None) -> dict:
    """module -> ``ModuleModel`` of the scene (``tools.experiments.irl_world.estimate_models``)."""
    return irl_world.estimate_models(irl_world.scene_spec(scene), model_cfg, progress=progress)


def synth_episodes(cfg: SynthConfig, models: dict, *, batch: int = 50, progress=None) -> dict:
    """Walk ``cfg.episodes`` synthetic episodes; returns the trajectory columns (numpy).

    Episodes run in lock-step batches of ``batch`` in the MuJoCo-free walkway world
    (``tools.experiments.irl_world.walk``); each draws everything from its own
    ``SeedSequence([seed, e])`` (layout, active modules, then its action uniforms and
    heading noise), so the result does not depend on ``batch``. ``progress(n)`` gets the
    number of episodes finished.
    """
    from scenes import fastlayout  # noqa: PLC0415

    spec = irl_world.scene_spec(cfg.scene)
    world = irl_world.make_world(spec, cfg.object_field_deg)
    protocol = ActivationProtocol(pools=(Pool(modules=MODULES, counts=cfg.active_counts),),
                                  episode_steps=cfg.episode_steps)
    w, g = cfg.weight_values, cfg.discount_values
    q = {m: w[m] * solve_q(models[m], g[m]).q for m in MODULES}
    sigma = math.sqrt(AvatarConfig().heading_noise_var_deg2)
    cols: dict[str, list] = {}
    for first in range(0, cfg.episodes, batch):
        ids = range(first, min(first + batch, cfg.episodes))
        rngs = [[np.random.default_rng(s) for s in np.random.SeedSequence([cfg.seed, e]).spawn(3)]
                for e in ids]
        layouts = [fastlayout.generate_layout(spec.layout, r[0]) for r in rngs]
        drawn = [protocol.draw(r[1]) for r in rngs]
        active = np.array([[m in on for m in MODULES] for on in drawn])
        draws = [(r[2].random(cfg.episode_steps), r[2].normal(0.0, sigma, cfg.episode_steps))
                 for r in rngs]
        part = irl_world.walk(world, layouts, active, np.array([d[0] for d in draws]),
                              np.array([d[1] for d in draws]), q, cfg.tau,
                              {m: w[m] for m in MODULES}, CONTINUOUS)
        part["episode"] = np.repeat(np.asarray(ids), cfg.episode_steps)
        for k, v in part.items():
            cols.setdefault(k, []).append(v)
        if progress is not None:
            progress(len(ids))
    return {k: np.concatenate(v) for k, v in cols.items()}


# --- the fit ----------------------------------------------------------------------------
def fit_trajectories(traj: Trajectories, models: dict, cfg: FitConfig = FitConfig(), *,
                     progress=None) -> dict:
    """The ``irl.json`` content: estimates with bootstrap 95 % intervals, log-likelihoods,
    and, when the file carries the truth, the truth and the errors."""
    obj = Objective([models[m] for m in traj.modules], traj.steps)
    est = fit(None, traj.steps, cfg, objective=obj)
    if progress is not None:
        progress()
    w, tau = normalise(est.theta)
    boot_t, boot_g = (bootstrap(None, traj.steps, est, cfg, objective=obj, progress=progress)
                      if cfg.bootstrap else (np.empty((0, len(traj.modules))),) * 2)
    boot_w, boot_tau = normalise(boot_t)
    n = len(traj.steps)
    out = {"modules": list(traj.modules), "n_steps": n,
           "n_episodes": int(len(np.unique(traj.steps.episodes))),
           "log_likelihood": est.log_likelihood,
           "log_likelihood_uniform": -n * math.log(N_ACTIONS),
           "converged": est.converged, "temperature": tau,
           "temperature_ci95": _ci(boot_tau), "bootstrap": int(len(boot_t)), "estimates": {}}
    for i, m in enumerate(traj.modules):
        out["estimates"][m] = {
            "weight": float(w[i]), "discount": float(est.gamma[i]),
            "weight_ci95": _ci(boot_w[:, i]), "discount_ci95": _ci(boot_g[:, i]),
            "weight_over_tau": float(est.theta[i]),
            "weight_over_tau_ci95": _ci(boot_t[:, i])}
    out["ratios"] = {f"{a}/{b}": {"estimate": float(est.theta[i] / est.theta[j]),
                                  "ci95": _ci(boot_t[:, i] / boot_t[:, j])}
                     for i, a in enumerate(traj.modules) for j, b in enumerate(traj.modules) if i < j}
    # "truth": a synthetic walker's values; "configured": a train run's rewards and gamma
    # (its learned policy is not the optimal one for them)
    for key, errors in (("truth", "errors"), ("configured", "errors_vs_configured")):
        if traj.meta.get(key):
            out[key] = truth_block(traj.meta[key], traj.modules)
            out[errors] = recovery_errors(out["estimates"], out[key])
            w = traj.meta[key]["weights"]
            for pair, r in out["ratios"].items():
                a, b = pair.split("/")
                r[key] = w[a] / w[b] if w[b] else None
    return out


def _ci(x) -> list[float] | None:
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return [float(np.percentile(x, 2.5)), float(np.percentile(x, 97.5))] if x.size >= 2 else None


def truth_block(truth: dict, modules) -> dict:
    """Reference values on the estimates' scale: weights of ``modules`` normalised to sum
    to M; the temperature on that scale when ``truth`` has ``tau``."""
    tau = truth.get("tau")
    w, scale = normalise(np.array([truth["weights"][m] for m in modules], float))
    return {"temperature": scale * tau if tau else None, "tau": tau,
            "estimates": {m: {"weight": float(w[i]), "discount": truth["discounts"][m],
                              "weight_raw": truth["weights"][m]} for i, m in enumerate(modules)}}


def recovery_errors(estimates: dict, truth: dict) -> dict:
    """Per module: relative weight error |ŵ − w| / |w| and absolute discount error."""
    out = {}
    for m, e in estimates.items():
        t = truth["estimates"][m]
        out[m] = {"weight_relative": abs(e["weight"] - t["weight"]) / abs(t["weight"]),
                  "discount_absolute": abs(e["discount"] - t["discount"])}
    return out


def surfaces(traj: Trajectories, models: dict, result: dict, *, n: int = 15) -> dict:
    """log L over (weight, discount) of each module, the others at the estimate; weights on
    the estimate's temperature scale, the grid ±4 bootstrap half-widths around the estimate
    (at least ±15 % in weight and ±0.03 in discount; ±50 % and ±0.15 without intervals).
    module -> {"weight": (n,), "discount": (n,), "ll": (n, n) [discount, weight]}."""
    obj = Objective([models[m] for m in traj.modules], traj.steps)
    tau = result["temperature"]
    theta = np.array([result["estimates"][m]["weight_over_tau"] for m in traj.modules])
    gamma = np.array([result["estimates"][m]["discount"] for m in traj.modules])
    out = {}
    for i, m in enumerate(traj.modules):
        e = result["estimates"][m]
        w0 = theta[i] * tau
        if e["weight_ci95"] and e["discount_ci95"]:
            dw = max(2.0 * (e["weight_ci95"][1] - e["weight_ci95"][0]), 0.15 * abs(w0))
            dg = max(2.0 * (e["discount_ci95"][1] - e["discount_ci95"][0]), 0.03)
        else:
            dw, dg = 0.5 * abs(w0), 0.15
        dw = dw or 1.0
        ws = np.linspace(w0 - dw, w0 + dw, n)
        gs = np.linspace(max(0.0, gamma[i] - dg), min(0.99, gamma[i] + dg), n)
        ll = np.empty((n, n))
        for a, gv in enumerate(gs):
            for b, wv in enumerate(ws):
                th, ga = theta.copy(), gamma.copy()
                th[i], ga[i] = wv / tau, gv
                ll[a, b] = obj.log_likelihood(th, ga)
        out[m] = {"weight": ws.tolist(), "discount": gs.tolist(), "ll": ll.tolist()}
    return out


# --- the recovery study -----------------------------------------------------------------
@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyConfig:
    """Recovery of random true values by the fit, as the number of episodes grows."""

    draws: int = 8
    """random draws of the true weights and discounts"""
    episodes: tuple[int, ...] = (25, 50, 100, 200)
    """fit on the first this-many episodes of each draw's walker"""
    true_weight_min: float = 0.5
    """true weights are drawn log-uniformly from [true_weight_min, true_weight_max]"""
    true_weight_max: float = 5.0
    """see true_weight_min"""
    true_discount_min: float = 0.5
    """true discounts are drawn uniformly from [true_discount_min, true_discount_max]"""
    true_discount_max: float = 0.95
    """see true_discount_min"""
    tau: float = 0.5
    """softmax temperature of every walker"""
    seed: int = 1
    """draw d uses SeedSequence([seed, d]) for its truth and seed·1000 + d for its walker"""
    scene: str = "default"
    """scene preset name or TOML path"""

    def __post_init__(self) -> None:
        if self.draws < 1 or not self.episodes or min(self.episodes) < 1:
            raise UserError(f"draws={self.draws!r}, episodes={self.episodes!r}: need >= 1 draw "
                            "and episode counts >= 1")
        if not 0 < self.true_weight_min <= self.true_weight_max:
            raise UserError(f"true_weight_min={self.true_weight_min!r}, true_weight_max={self.true_weight_max!r}: "
                            "need 0 < min <= max")
        if not 0 <= self.true_discount_min <= self.true_discount_max < 1:
            raise UserError(f"true_discount_min={self.true_discount_min!r}, true_discount_max={self.true_discount_max!r}: "
                            "need 0 <= min <= max < 1")
        if not self.tau > 0:
            raise UserError(f"tau={self.tau!r}: must be > 0")

    def truth(self, draw: int) -> tuple[dict[str, float], dict[str, float]]:
        """(weights, discounts) of draw ``draw``."""
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, draw]))
        lw = rng.uniform(math.log(self.true_weight_min), math.log(self.true_weight_max), len(MODULES))
        g = rng.uniform(self.true_discount_min, self.true_discount_max, len(MODULES))
        return ({m: round(float(math.exp(v)), 4) for m, v in zip(MODULES, lw)},
                {m: round(float(v), 4) for m, v in zip(MODULES, g)})


def _format(values: dict) -> str:
    return ",".join(f"{m}={v:g}" for m, v in values.items())


def steps_of(columns: dict, n_episodes: int | None = None) -> Trajectories:
    """In-memory ``Trajectories`` of synthetic ``columns`` (every module), optionally only
    the episodes with id < ``n_episodes``."""
    keep = np.ones(len(columns["action"]), bool) if n_episodes is None else columns["episode"] < n_episodes
    states = np.stack([np.where(columns[f"active_{m}"][keep], columns[f"state_{m}"][keep], -1)
                       for m in MODULES], axis=1)
    return Trajectories(modules=MODULES, meta={}, path=Path("<memory>"),
                        steps=Steps(states=states, actions=columns["action"][keep],
                                    episodes=columns["episode"][keep]))


def recovery_study(cfg: StudyConfig, models: dict, fit_cfg: FitConfig = FitConfig(), *,
                   progress=None) -> dict:
    """``study.json``: per draw the truth and, per episode count, the estimates and errors
    (bootstrap intervals at the largest count only); ``summary[n]`` = worst and median
    errors over the draws. ``progress()`` after every fit."""
    largest = max(cfg.episodes)
    draws = []
    for d in range(cfg.draws):
        weights, discounts = cfg.truth(d)
        synth = SynthConfig(weights=_format(weights), discounts=_format(discounts), tau=cfg.tau,
                            episodes=largest, seed=cfg.seed * 1000 + d, scene=cfg.scene)
        columns = synth_episodes(synth, models)
        truth = {"weights": weights, "discounts": discounts, "tau": cfg.tau}
        fits = {}
        for n in sorted(cfg.episodes):
            traj = dataclasses.replace(steps_of(columns, n), meta={"truth": truth})
            boot = fit_cfg if n == largest else dataclasses.replace(fit_cfg, bootstrap=0)
            fits[str(n)] = fit_trajectories(traj, models, boot)
            if progress is not None:
                progress()
        draws.append({"draw": d, "truth": truth, "walker_seed": synth.seed, "fits": fits})
    summary = {}
    for n in sorted(cfg.episodes):
        we = [e["weight_relative"] for dr in draws for e in dr["fits"][str(n)]["errors"].values()]
        ge = [e["discount_absolute"] for dr in draws for e in dr["fits"][str(n)]["errors"].values()]
        summary[str(n)] = {"weight_relative_max": float(np.max(we)),
                           "weight_relative_median": float(np.median(we)),
                           "discount_absolute_max": float(np.max(ge)),
                           "discount_absolute_median": float(np.median(ge)),
                           "draws_within_10pct_and_0.05": int(sum(
                               all(e["weight_relative"] <= 0.10 and e["discount_absolute"] <= 0.05
                                   for e in dr["fits"][str(n)]["errors"].values()) for dr in draws))}
    return {"config": dataclasses.asdict(cfg), "fit": dataclasses.asdict(fit_cfg),
            "draws": draws, "summary": summary}

"""Compare ``walter train`` runs: behaviour per task and reward estimates, as a table + figure.

For each run folder (its summary.json) the episodes are split into *initial* (the first
``window`` episodes) and *learned* (the last ``window``); a run made with
``--policy random`` gives one group, *random*, of all its episodes. Per group, over the
episodes where the task's module was active:

* litter: litter objects collected per episode;
* obstacle: obstacles hit per episode, steps spent intersecting one, and the hit fraction
  = Σ obstacles hit / Σ obstacles passed within 1 m (``tools.experiments.episode.NEAR_M``), which
  compares walkers that stay among the obstacles with walkers that leave them;
* walkway: fraction of steps on the walkway.

Each value is ``{mean, ci95}`` (Student-t 95 % half-width over episodes); for the hit
fraction the mean is the ratio of the sums and ci95 that of the per-episode fractions.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from tools.experiments.stats import mean_ci95
from modules.errors import UserError

TASKS = (
    ("litter_collected", "litter", "litter collected / episode"),
    ("obstacles_hit", "obstacle", "obstacles hit / episode"),
    ("obstacle_hit_steps", "obstacle", "steps intersecting an obstacle / episode"),
    ("obstacle_hit_fraction", "obstacle", "obstacles hit / obstacles passed within 1 m"),
    ("on_walkway_fraction", "walkway", "fraction of steps on the walkway"),
)
"""(row key, module that must be active, label)."""
_SHORT = {"litter_collected": "litter", "obstacles_hit": "obst. hit",
          "obstacle_hit_steps": "obst. hit steps", "obstacle_hit_fraction": "hit / passed",
          "on_walkway_fraction": "on walkway"}


def load_summary(run_dir) -> dict:
    """summary.json of a run folder, checked for what compare reads; ``UserError`` naming
    the folder (and the field) if it is missing, not strict JSON or malformed."""
    from tools.experiments.io import read_json  # noqa: PLC0415

    where = f"run {str(run_dir)!r}: summary.json"
    if not (Path(run_dir) / "summary.json").is_file():
        raise UserError(f"run {str(run_dir)!r}: no summary.json in it (not a walter train run)")
    summary = read_json(Path(run_dir) / "summary.json", where)
    _check_summary(summary, where)
    return summary


def _number(x, *, none: bool = False) -> bool:
    if x is None:
        return none
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _check_summary(s, where: str) -> None:
    if not isinstance(s, dict):
        raise UserError(f"{where}: must hold a JSON object")
    if not isinstance(s.get("config"), dict):
        raise UserError(f"{where}: 'config' must be an object")
    rows = s.get("episodes")
    if not isinstance(rows, list):
        raise UserError(f"{where}: 'episodes' must be a list of episode rows")
    for i, r in enumerate(rows):
        if not isinstance(r, dict):
            raise UserError(f"{where}: episodes[{i}] must be an object")
        active = r.get("active")
        if not (isinstance(active, list) and all(isinstance(m, str) for m in active)):
            raise UserError(f"{where}: episodes[{i}].active must be a list of module names")
        for key, module, _ in TASKS:
            if key != "obstacle_hit_fraction" and module in active and not _number(r.get(key)):
                raise UserError(f"{where}: episodes[{i}].{key}={r.get(key)!r}: must be a number")
        if "obstacles_passed_near" in r and not (
                _number(r["obstacles_passed_near"]) and _number(r.get("obstacles_hit"))
                and _number(r.get("obstacle_hit_fraction"), none=True)):
            raise UserError(f"{where}: episodes[{i}]: obstacles_passed_near, obstacles_hit and "
                            "obstacle_hit_fraction must be numbers (the fraction may be null)")
    est = s.get("reward_estimates", {})
    if not (isinstance(est, dict) and all(isinstance(v, dict) for v in est.values())):
        raise UserError(f"{where}: 'reward_estimates' must map modules to objects")
    for m, block in est.items():
        for key in ("normalised_rms_error_initial", "normalised_rms_error",
                    "mean_estimate_on_paid", "configured_reward",
                    "normalised_rms_error_first_checkpoint"):
            if key in block and not _number(block[key], none=True):
                raise UserError(f"{where}: reward_estimates.{m}.{key}={block[key]!r}: must be "
                                "a number or null")


def unique_labels(run_dirs) -> list[str]:
    """One label per run: the folder name, or as many trailing path parts as make it
    unique (``x/train`` and ``y/train``); the full path when nothing shorter differs."""
    parts = [Path(r).resolve().parts for r in run_dirs]
    labels = []
    for i, p in enumerate(parts):
        for n in range(1, len(p) + 1):
            label = "/".join(p[-n:])
            if sum("/".join(q[-n:]) == label for q in parts) == 1 or n == len(p):
                break
        labels.append(label if n < len(p) else str(Path(*p)))
    return labels


def groups(summary: dict, window: int) -> dict[str, list[dict]]:
    """{"initial": rows, "learned": rows} or {"random": rows} for a policy=random run."""
    rows = summary["episodes"]
    if summary["config"].get("policy") == "random":
        return {"random": rows}
    w = min(window, len(rows))
    return {"initial": rows[:w], "learned": rows[len(rows) - w:]}


def behaviour(rows: list[dict]) -> dict[str, dict]:
    """{row key: {mean, ci95, episodes}} of TASKS over ``rows``."""
    out = {}
    for key, module, _ in TASKS:
        on = [r for r in rows if module in r["active"]]
        if key == "obstacle_hit_fraction":
            on = [r for r in on if "obstacles_passed_near" in r]
            near = sum(r["obstacles_passed_near"] for r in on)
            hit = sum(r["obstacles_hit"] for r in on)
            per = [r["obstacle_hit_fraction"] for r in on if r["obstacle_hit_fraction"] is not None]
            ci = mean_ci95(per)["ci95"]
            out[key] = {"mean": hit / near if near else None, "ci95": ci,
                        "episodes": len(on), "hit": hit, "passed_near": near}
            continue
        out[key] = {**mean_ci95([r[key] for r in on]), "episodes": len(on)}
    for b in out.values():   # JSON has no NaN: no data is null
        b.update({k: None for k in ("mean", "ci95") if b[k] is None or not np.isfinite(b[k])})
    return out


def compare(run_dirs, *, window: int = 100, labels=None) -> dict:
    """{label: {"config": ..., "groups": {group: behaviour}, "reward_estimates": ...}}."""
    if window < 1:
        raise UserError(f"window={window!r}: must be an integer >= 1")
    run_dirs = list(run_dirs)
    resolved = [Path(r).resolve() for r in run_dirs]
    twice = [str(r) for i, r in enumerate(run_dirs) if resolved[i] in resolved[:i]]
    if twice:
        raise UserError(f"run {twice[0]!r}: given twice")
    labels = list(labels) if labels else unique_labels(run_dirs)
    if len(labels) != len(run_dirs):
        raise UserError(f"labels={','.join(labels)!r}: need one label per run ({len(run_dirs)})")
    repeated = sorted({x for x in labels if labels.count(x) > 1})
    if repeated or not all(labels):
        raise UserError(f"labels={','.join(labels)!r}: must be distinct and non-empty")
    out = {}
    for label, run in zip(labels, run_dirs):
        s = load_summary(run)
        out[label] = {"run": str(run), "episodes": len(s["episodes"]),
                      "learner": s["config"].get("learner"),
                      "perception": s["config"].get("perception"),
                      "groups": {g: behaviour(rows) for g, rows in groups(s, window).items()},
                      "reward_estimates": s.get("reward_estimates", {})}
    return out


def _num(x, spec: str = ".3f") -> str:
    """A number for the tables; None (JSON null: no data) and NaN as a dash."""
    return "–" if x is None or x != x else format(x, spec)


def format_table(result: dict) -> str:
    """Plain-text tables: behaviour per (run, group), then reward estimates per run."""
    lines = ["behaviour (mean per episode where the task's module was active; ± 95 % CI)"]
    head = f"{'run / group':28s}" + "".join(f"{_SHORT[k]:>20s}" for k, _, _ in TASKS)
    lines.append(head)
    for label, r in result.items():
        for g, b in r["groups"].items():
            cells = "".join(f"{_num(b[k]['mean']):>12s} ±{_num(b[k]['ci95']):<6s}" for k, _, _ in TASKS)
            lines.append(f"{(label + ' / ' + g)[:28]:28s}{cells}")
    lines.append("")
    lines.append("reward estimates: normalised RMS error initial → first checkpoint → final; "
                 "mean r̂ per payment (configured)")
    for label, r in result.items():
        parts = []
        for m, e in r["reward_estimates"].items():
            parts.append(f"{m} {_num(e.get('normalised_rms_error_initial'))} → "
                         f"{_num(e.get('normalised_rms_error_first_checkpoint'))} → "
                         f"{_num(e.get('normalised_rms_error'))}; "
                         f"{_num(e.get('mean_estimate_on_paid'), '.2f')} "
                         f"({_num(e.get('configured_reward'), 'g')})")
        lines.append(f"{label} [{r['learner']}, {r['perception']}, {r['episodes']} ep.]: "
                     + " | ".join(parts))
    return "\n".join(lines)

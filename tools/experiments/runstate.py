"""Run state of ``walter train``: reward parsing, per-episode seeds, checkpoints, summary.

Random streams: episode ``e`` of a run with seed ``s`` draws everything (scene, active
modules, action noise, perception noise, softmax draws) from
``SeedSequence([s, e]).spawn(3)`` = (env, agent, perception); the initial tables come
from ``SeedSequence([s, INIT_STREAM])``. No random state crosses an episode boundary, so
a run resumed at an episode boundary replays exactly what the uninterrupted run did.

``checkpoint.npz`` (written atomically) holds the agent's tables (Q, r̂, initial Q/r̂,
credit-rule state, evaluation counters), ``next_episode``, the per-episode rows so far,
the errors at the first checkpoint and the config JSON it belongs to (the next episode's
Generators need no saving: they are made afresh from the seed and the episode index).
"""
from __future__ import annotations

import io
import json
import math
import zipfile
from pathlib import Path

import numpy as np

from modules.constants import DEFAULT_REWARDS, MODULES
from tools.experiments import io as wio
from modules.errors import UserError

INIT_STREAM = 2**31 - 1
"""Second SeedSequence word of the initial-table stream (never an episode index)."""
CHECKPOINT = "checkpoint.npz"
# config fields that may differ on --resume (everything else must match the run)
RESUMABLE_CHANGES = ("episodes", "trajectories")


def parse_rewards(text: str) -> dict[str, float]:
    """``"litter=4,obstacle=1,walkway=0.8"`` -> {module: reward}; unnamed modules keep the
    defaults (4, 1, 0.8). Raises a one-line ``ValueError`` on bad input."""
    hint = "expected e.g. litter=4,obstacle=1,walkway=0.8"
    out = dict(DEFAULT_REWARDS)
    seen: set[str] = set()
    items = [t.strip() for t in str(text).split(",")]
    if not any(items):
        raise UserError(f"rewards={text!r}: empty; {hint}")
    for item in items:
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq:
            raise UserError(f"rewards={text!r}: {item!r} has no '='; {hint}")
        if name not in MODULES:
            raise UserError(f"rewards={text!r}: unknown module {name!r}; allowed: "
                             f"{', '.join(MODULES)}")
        if name in seen:
            raise UserError(f"rewards={text!r}: {name} given twice")
        try:
            number = float(value)
        except ValueError:
            raise UserError(f"rewards={text!r}: {name}={value.strip()!r} is not a number; "
                             f"{hint}") from None
        if not math.isfinite(number):
            raise UserError(f"rewards={text!r}: {name} must be finite")
        seen.add(name)
        out[name] = number
    return out


def episode_generators(seed: int, episode: int) -> tuple[np.random.Generator, ...]:
    """(env, agent, perception) Generators of one episode (see module docstring)."""
    return tuple(np.random.default_rng(s)
                 for s in np.random.SeedSequence([int(seed), int(episode)]).spawn(3))


def init_generator(seed: int) -> np.random.Generator:
    """Generator of the random initial Q and r̂ tables."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), INIT_STREAM]))


def save_checkpoint(out: Path, *, config: dict, agent_state: dict, next_episode: int,
                    rows: list, first_checkpoint: dict | None) -> None:
    """Write ``out/checkpoint.npz`` atomically (see module docstring)."""
    meta = {"config": config, "next_episode": int(next_episode), "rows": rows,
            "first_checkpoint": first_checkpoint}
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta, allow_nan=True)), **agent_state)
    wio.write_bytes(out / CHECKPOINT, buf.getvalue())


def load_checkpoint(out: Path, config: dict) -> dict:
    """Read and check ``out/checkpoint.npz`` against ``config`` (the run's config.json).

    Returns {"agent_state", "next_episode", "rows", "first_checkpoint"}.
    Raises a one-line ``ValueError`` when it is missing, corrupt or from another run.
    """
    path = out / CHECKPOINT
    if not path.is_file():
        raise UserError(f"--resume {str(out)!r}: no {CHECKPOINT} in it")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.array(data[k]) for k in data.files}
        meta = json.loads(str(arrays.pop("meta")))
        next_episode, rows = int(meta["next_episode"]), list(meta["rows"])
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, TypeError) as exc:
        msg = " ".join(str(exc).split()) or type(exc).__name__
        raise UserError(f"{str(path)!r}: corrupt checkpoint ({msg})") from None
    saved = meta.get("config", {})
    diff = sorted(k for k in set(saved) | set(config)
                  if k not in RESUMABLE_CHANGES and saved.get(k) != config.get(k))
    if diff:
        k = diff[0]
        raise UserError(f"{str(path)!r}: belongs to another run: {k}={saved.get(k)!r} in the "
                         f"checkpoint, {config.get(k)!r} in this run's config")
    if len(rows) != next_episode:
        raise UserError(f"{str(path)!r}: corrupt checkpoint ({len(rows)} episode rows for "
                         f"next_episode={next_episode})")
    return {"agent_state": arrays, "next_episode": next_episode, "rows": rows,
            "first_checkpoint": meta.get("first_checkpoint")}

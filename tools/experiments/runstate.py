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

import dataclasses
import io
import json
import math
import typing
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from modules.constants import DEFAULT_REWARDS, MODULES
from tools.experiments import io as wio
from modules.errors import UserError

INIT_STREAM = 2**31 - 1
"""Second SeedSequence word of the initial-table stream (never an episode index)."""
CHECKPOINT = "checkpoint.npz"
# config fields that may differ on --resume (everything else must match the run)
RESUMABLE_CHANGES = ("episodes", "trajectories")

ADDED_FIELDS = {"min_visits": 0, "gaze_horizon": 1}
"""Config fields added after runs were written, with the value those runs had: a
config.json or checkpoint without one resumes with it (``with_added_fields``)."""


def with_added_fields(config: dict) -> dict:
    """``config`` (a run's saved config fields) with every missing ``ADDED_FIELDS`` entry."""
    return {**ADDED_FIELDS, **config}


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
    np.savez(buf, meta=np.array(wio.dumps(meta)), **agent_state)
    wio.write_bytes(out / CHECKPOINT, buf.getvalue())


def load_checkpoint(out: Path, config: dict) -> dict:
    """Read and check ``out/checkpoint.npz`` against ``config`` (the run's config.json).

    Returns {"agent_state", "next_episode", "rows", "first_checkpoint"}.
    Raises a one-line ``UserError`` when it is missing, corrupt or from another run.
    """
    path = out / CHECKPOINT
    if not path.is_file():
        raise UserError(f"--resume {str(out)!r}: no {CHECKPOINT} in it")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: np.array(data[k]) for k in data.files}
        meta = json.loads(str(arrays.pop("meta")))
        next_episode, rows = meta["next_episode"], meta["rows"]
    except ValueError as exc:
        if "allow_pickle" in str(exc):   # never unpickle a file: it can run code
            raise UserError(f"{str(path)!r}: corrupt checkpoint (it holds pickled Python "
                            "objects, which walter never loads)") from None
        raise UserError(f"{str(path)!r}: corrupt checkpoint ({_msg(exc)})") from None
    except (OSError, KeyError, EOFError, zipfile.BadZipFile, TypeError) as exc:
        raise UserError(f"{str(path)!r}: corrupt checkpoint ({_msg(exc)})") from None
    if not (isinstance(next_episode, int) and next_episode >= 0 and isinstance(rows, list)
            and all(isinstance(r, dict) and r.get("episode") == i for i, r in enumerate(rows))):
        raise UserError(f"{str(path)!r}: corrupt checkpoint (next_episode or rows malformed)")
    saved = meta.get("config", {})
    saved = with_added_fields(saved) if isinstance(saved, dict) else saved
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


def _msg(exc: BaseException) -> str:
    return " ".join(str(exc).split())[:160] or type(exc).__name__


def config_from_json(cls: type, data: Any, where: str):
    """An instance of the frozen config dataclass ``cls`` from parsed JSON ``data``.

    Every field must be present with its annotated type (int, float, str, bool, a
    ``Literal``, ``tuple[X, ...]`` from a JSON list, ``Optional``); unknown keys are
    refused. ``UserError`` names ``where``, the field and the value.
    """
    if not isinstance(data, dict):
        raise UserError(f"{where}: must hold a JSON object of config fields")
    hints = typing.get_type_hints(cls)
    fields = [f for f in dataclasses.fields(cls) if f.init]
    unknown = sorted(set(data) - {f.name for f in fields})
    if unknown:
        raise UserError(f"{where}: unknown field {unknown[0]!r}")
    values = {}
    for f in fields:
        if f.name not in data:
            raise UserError(f"{where}: field {f.name!r} is missing")
        ok, value = _typed(hints[f.name], data[f.name])
        if not ok:
            raise UserError(f"{where}: {f.name}={data[f.name]!r}: wrong type, expected "
                            f"{_type_name(hints[f.name])}")
        values[f.name] = value
    try:
        return cls(**values)
    except ValueError as exc:
        raise UserError(f"{where}: {exc}") from None


def _typed(tp, value) -> tuple[bool, Any]:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is bool:
        return isinstance(value, bool), value
    if tp is int:
        return isinstance(value, int) and not isinstance(value, bool), value
    if tp is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        return ok, float(value) if ok else value
    if tp is str:
        return isinstance(value, str), value
    if origin is typing.Literal:
        return value in args and isinstance(value, type(args[0])), value
    if origin is tuple:
        if not isinstance(value, list):
            return False, value
        items = [_typed(args[0], v) for v in value]
        return all(ok for ok, _ in items), tuple(v for _, v in items)
    if origin is typing.Union and type(None) in args:
        if value is None:
            return True, None
        return _typed(next(a for a in args if a is not type(None)), value)
    raise TypeError(f"unsupported config field type {tp!r}")


def _type_name(tp) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Literal:
        return "one of " + ", ".join(map(repr, args))
    if origin is tuple:
        return f"a list of {_type_name(args[0])}"
    if origin is typing.Union:
        return " or ".join("null" if a is type(None) else _type_name(a) for a in args)
    return {bool: "true or false", int: "an integer", float: "a number",
            str: "a string"}.get(tp, str(tp))

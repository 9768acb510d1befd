"""The sweep spec (TOML) of ``walter sweep``: parsing, validation, cell expansion.

    command = "train"              # train | gridworld | eval-gaze
    [base]                         # options every cell shares
    perception = "privileged"
    episodes = 30
    [grid]                         # product axes: one value list per key
    seed = [0, 1, 2]
    learner = ["beta=0.1", "variance", "oracle", "naive"]
    [zip]                          # optional: lists of equal length stepped together
    alpha = [0.1, 0.2]             # (one axis of the product; [[zip]] for several)
    tau_end = [0.05, 0.02]

Keys are the command's option names with ``-`` written ``_`` (its config dataclass
fields, plus ``CellCommand.extras``). Every value is checked against the field's type
(as the command's option parser, ``tools.cli.args``, types it) and every cell's config is
built, so a sweep refuses what the command refuses, before anything runs. A list-typed
option (e.g. eval-gaze ``noise``) takes a TOML list or a comma-separated string; in
``[grid]`` each axis value is then itself a list.
"""
from __future__ import annotations

import dataclasses
import itertools
import json
import os
import re
import sys
import typing
from pathlib import Path
from typing import Any

from modules.errors import UserError
from tools.experiments.sweep_cells import CellCommand, cell_command

TOP_KEYS = ("command", "base", "grid", "zip")
SWEEP_OWNED = ("out", "resume")
"""options of the commands that the sweep itself sets for every cell"""
PATH_KEYS = ("policy",)
"""options that name a folder: made absolute (workers may run in another folder)"""


@dataclasses.dataclass(frozen=True)
class Cell:
    """One run of the sweep: its folder name, the command's config and extra options."""

    name: str
    config: Any
    extras: dict

    def config_dict(self) -> dict:
        """The cell's full config as JSON data (defaults included, the extras that are set
        added)."""
        extras = {k: v for k, v in self.extras.items() if v is not None}
        return json.loads(json.dumps({**dataclasses.asdict(self.config), **extras}))


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A validated spec: ``spec`` is its normalised JSON form (saved as spec.json)."""

    command: str
    spec: dict
    cells: tuple[Cell, ...]
    axes: tuple[str, ...]

    @property
    def cell_command(self) -> CellCommand:
        return cell_command(self.command)


def _toml_loads(text: str) -> dict:
    if sys.version_info >= (3, 11):
        import tomllib  # noqa: PLC0415
    else:  # pragma: no cover
        import tomli as tomllib  # noqa: PLC0415
    return tomllib.loads(text)


def read_spec(path) -> dict:
    """The spec file as a dict; UserError naming the file if it is missing or not TOML."""
    path = Path(path)
    try:
        raw = _toml_loads(path.read_text())
    except OSError as exc:
        raise UserError(f"spec {str(path)!r}: cannot read it ({exc.strerror or exc})") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise UserError(f"spec {str(path)!r}: not valid TOML ({' '.join(str(exc).split())})") from None
    return normalise(raw, where=str(path))


def normalise(raw: dict, *, where: str = "spec") -> dict:
    """Check the spec's shape; returns {"command", "base", "grid", "zip": [tables]}."""
    extra = [k for k in raw if k not in TOP_KEYS]
    if extra:
        raise UserError(f"{where}: unknown top-level key {extra[0]!r}; allowed: {', '.join(TOP_KEYS)}")
    if "command" not in raw:
        raise UserError(f"{where}: no command; give command = one of train, gridworld, eval-gaze")
    cell_command(raw["command"])
    base, grid, zips = raw.get("base", {}), raw.get("grid", {}), raw.get("zip", [])
    zips = [zips] if isinstance(zips, dict) else zips
    for table, value in (("base", base), ("grid", grid)):
        if not isinstance(value, dict):
            raise UserError(f"{where}: [{table}] must be a table of options, got {value!r}")
    if not isinstance(zips, list) or not all(isinstance(z, dict) for z in zips):
        raise UserError(f"{where}: zip must be a table ([zip]) or tables ([[zip]]) of lists")
    spec = json.loads(json.dumps({"command": raw["command"], "base": base, "grid": grid,
                                  "zip": zips}, default=_no_json(where)))
    _check_axes(spec, where)
    return spec


def _no_json(where: str):
    def refuse(obj):
        raise UserError(f"{where}: value {obj!r} ({type(obj).__name__}): allowed are numbers, "
                        "strings, booleans and lists")
    return refuse


def _check_axes(spec: dict, where: str) -> None:
    seen = {k: "base" for k in spec["base"]}
    tables = [("grid", spec["grid"])] + [(f"zip[{i}]", z) for i, z in enumerate(spec["zip"])]
    for name, table in tables:
        lengths = set()
        for key, values in table.items():
            if key in seen:
                raise UserError(f"{where}: {key!r} is in both [{seen[key]}] and [{name}]; "
                                "give each option once")
            seen[key] = name
            if not isinstance(values, list):
                raise UserError(f"{where}: [{name}] {key} = {values!r}: must be a list of values")
            if not values:
                raise UserError(f"{where}: [{name}] {key} = []: empty axis, the grid has no cells")
            lengths.add(len(values))
        if name.startswith("zip") and len(lengths) > 1:
            raise UserError(f"{where}: [{name}] lists have different lengths "
                            f"{sorted(lengths)}; zipped lists must be equally long")
    if not any(spec["grid"].values()) and not any(z for z in spec["zip"]):
        raise UserError(f"{where}: empty grid: give [grid] (or [zip]) lists, e.g. seed = [0, 1]")


# -- options ------------------------------------------------------------------------------
def option_types(command: str) -> dict[str, object]:
    """{key: type} of every option the spec may give for ``command`` (extras: str)."""
    entry = cell_command(command)
    cls = entry.config_cls()
    hints = typing.get_type_hints(cls)
    types = {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.init}
    types.update({name: str for name in entry.extras})
    return types


def _name(tp) -> str:
    return {int: "an integer", float: "a number", str: "a string", bool: "true or false"}.get(
        tp, str(tp))


def convert(tp, value):
    """``value`` (TOML data) as type ``tp``; ValueError saying what is expected otherwise.

    int: an integer (not a bool, not 2.5); float: any number; str: a string; bool: true /
    false; Literal: one of its values; tuple[T, ...]: a list or a comma-separated string
    of T; Optional[T]: T.
    """
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Union and type(None) in args:
        return convert(next(a for a in args if a is not type(None)), value)
    if origin is typing.Literal:
        if value not in args or isinstance(value, bool):
            raise ValueError(f"must be one of {', '.join(map(str, args))}")
        return value
    if origin is tuple:
        items = value if isinstance(value, list) else (
            [t.strip() for t in value.split(",") if t.strip()] if isinstance(value, str) else None)
        if not items:
            raise ValueError("expected a non-empty list")
        elem = args[0]
        if isinstance(value, str) and elem in (int, float):
            try:
                items = [elem(t) for t in items]
            except ValueError:
                raise ValueError(f"expected a list of {elem.__name__}, got {value!r}") from None
        return tuple(convert(elem, v) for v in items)
    ok = {bool: isinstance(value, bool),
          int: isinstance(value, int) and not isinstance(value, bool),
          float: isinstance(value, (int, float)) and not isinstance(value, bool),
          str: isinstance(value, str)}
    if tp not in ok:
        raise TypeError(f"option type {tp!r} is not supported in a sweep")
    if not ok[tp]:
        raise ValueError(f"expected {_name(tp)}")
    return float(value) if tp is float else value


def _typed(types: dict, key: str, value):
    value = convert(types[key], value)
    if key in PATH_KEYS:
        value = os.path.abspath(value)
    return value


def _check_key(key: str, allowed: set[str], command: str, where: str) -> None:
    if key in SWEEP_OWNED:
        raise UserError(f"{where}: {key!r} is set by the sweep for every cell (DIR/cells/<name>); "
                        "remove it from the spec")
    if key not in allowed:
        hint = f" (write it {key.replace('-', '_')!r})" if key.replace("-", "_") in allowed else ""
        raise UserError(f"{where}: unknown key {key!r} for {command}{hint}; allowed: "
                        f"{', '.join(sorted(allowed))}")


# -- cells --------------------------------------------------------------------------------
def _axes(spec: dict) -> list[list[dict]]:
    """Each product axis as a list of {key: value} assignments."""
    axes = [[{k: v} for v in values] for k, values in spec["grid"].items()]
    for z in spec["zip"]:
        if z:
            n = len(next(iter(z.values())))
            axes.append([{k: z[k][i] for k in z} for i in range(n)])
    return axes


def _name_part(value) -> str:
    text = "+".join(str(v) for v in value) if isinstance(value, list) else str(value)
    if isinstance(value, bool):
        text = text.lower()
    if len(text) > 40 and os.sep in text:
        text = Path(text).name
    return re.sub(r"[^A-Za-z0-9._=+-]", "-", text)[:40]


def cell_names(assignments: list[dict]) -> list[str]:
    """Readable folder names ``key=value,key=value``; made unique with ``~<index>``."""
    names = [",".join(f"{k}={_name_part(v)}" for k, v in a.items()) for a in assignments]
    counts: dict[str, int] = {}
    for n in names:
        counts[n] = counts.get(n, 0) + 1
    return [n if counts[n] == 1 else f"{n}~{i}" for i, n in enumerate(names)]


def load_sweep(path) -> Sweep:
    """Read, validate and expand the spec at ``path`` (see :func:`build_sweep`)."""
    return build_sweep(read_spec(path), where=str(path))


def build_sweep(spec: dict, *, where: str = "spec") -> Sweep:
    """Expand a normalised spec into cells, validating every cell; UserError otherwise."""
    spec = normalise(spec, where=where)
    command = spec["command"]
    types = option_types(command)
    tables = [("base", spec["base"]), ("grid", spec["grid"])] + \
        [(f"zip[{i}]", z) for i, z in enumerate(spec["zip"])]
    for table, options in tables:
        for key, value in options.items():
            _check_key(key, set(types), command, where)
            for v in [value] if table == "base" else value:
                try:
                    _typed(types, key, v)
                except ValueError as exc:
                    raise UserError(f"{where}: [{table}] {key} = {json.dumps(v)}: {exc}") from None
    assignments = [dict(itertools.chain.from_iterable(a.items() for a in combo))
                   for combo in itertools.product(*_axes(spec))]
    entry = cell_command(command)
    cls = entry.config_cls()
    cells = []
    for name, assign in zip(cell_names(assignments), assignments):
        options = {k: _typed(types, k, v) for k, v in {**spec["base"], **assign}.items()}
        try:
            cfg = cls(**{k: v for k, v in options.items() if k not in entry.extras})
        except ValueError as exc:
            raise UserError(f"{where}: cell {name}: {exc}") from None
        extras = {k: options.get(k) for k in entry.extras}
        try:
            entry.check_extras(extras)
        except ValueError as exc:
            raise UserError(f"{where}: cell {name}: {exc}") from None
        cells.append(Cell(name=name, config=cfg, extras=extras))
    return Sweep(command=command, spec=spec, cells=tuple(cells), axes=tuple(assignments[0]))


def first_difference(a: dict, b: dict, prefix: str = "") -> str | None:
    """Dotted path of the first key where two JSON dicts differ (None if equal)."""
    for k in list(a) + [k for k in b if k not in a]:
        path = f"{prefix}{k}"
        va, vb = a.get(k, "<absent>"), b.get(k, "<absent>")
        if isinstance(va, dict) and isinstance(vb, dict):
            sub = first_difference(va, vb, path + ".")
            if sub:
                return sub
        elif va != vb:
            return f"{path} = {json.dumps(va)} there, {json.dumps(vb)} here"
    return None

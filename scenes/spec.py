"""TOML scene specs: load, validate, resolve templates.

A spec chooses the walkway shape, object counts and placement, the start pose, the MJCF
templates and a seed (see docs/scenes.md for every field). Every problem raises a
one-line ``ValueError`` naming the file, the field and what is allowed.
"""
from __future__ import annotations

import dataclasses
import math
try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib
from pathlib import Path
from typing import Any

import numpy as np

from scenes.layout import PIECE_KINDS, LayoutConfig, WalkwayPiece, check_placement
from modules.errors import UserError

ASSETS_DIR = Path(__file__).resolve().parent.parent / "assets"
PRESETS_DIR = ASSETS_DIR / "presets"
TEMPLATE_KINDS = ("ground", "walkway", "litter", "obstacle")
DEFAULT_TEMPLATES = {
    "ground": "templates/ground.xml",
    "walkway": "templates/walkway_segment.xml",
    "litter": "templates/litter.xml",
    "obstacle": "templates/obstacle.xml",
}
# The element each template must contain: kind -> (geom name, required geom type or None).
TEMPLATE_NEEDS = {
    "ground": ("ground", "plane"),
    "walkway": ("segment", "box"),
    "litter": ("shape", None),
    "obstacle": ("shape", None),
}

# section -> key -> (LayoutConfig field or None, kind); kind: float, int, str, range
_SCHEMA: dict[str, dict[str, tuple[str | None, str]]] = {
    "": {"description": (None, "str"), "seed": (None, "int")},
    "walkway": {"length_m": ("length_m", "float"), "width_m": ("width_m", "float"),
                "segment_length_m": ("segment_length_m", "float"),
                "max_turn_deg": ("max_turn_deg", "float"),
                "max_heading_deg": ("max_heading_deg", "float")},
    "objects": {"litter_count": ("litter_count", "range"),
                "obstacle_count": ("obstacle_count", "range"),
                "radius_m": ("object_radius_m", "float"), "band_m": ("band_m", "float"),
                "min_separation_m": ("min_separation_m", "float"),
                "start_clear_m": ("start_clear_m", "float"),
                "end_margin_m": ("end_margin_m", "float")},
    "start": {"along_m": ("start_along_m", "float"), "offset_m": ("start_offset_m", "float"),
              "heading_deg": ("start_heading_deg", "float")},
    "templates": {kind: (None, "str") for kind in TEMPLATE_KINDS},
}
_PIECE_KEYS = {"kind": "str", "length_m": "float", "turn_deg": "float"}
"""Keys of one ``[[walkway.piece]]`` table and their kinds."""
_POLYLINE_KEYS = ("segment_length_m", "max_turn_deg", "max_heading_deg")
"""[walkway] keys of the random polyline, which explicit pieces replace."""
MAX_SEED = 2**32 - 1
"""Largest layout seed (dm_control's ``RandomState`` takes 32-bit seeds)."""
MIN_THICKNESS_M = 1e-4
"""Smallest half thickness (third size value) of the walkway template's segment box."""
_ALLOWED = {"float": "a number", "int": "an integer >= 0", "str": "a string",
            "range": "[min, max] integers with 0 <= min <= max"}


@dataclasses.dataclass(frozen=True, kw_only=True)
class SceneSpec:
    """A validated scene spec."""

    name: str
    """Preset name or file stem."""
    path: Path
    """The TOML file it was read from."""
    description: str
    """One-line description."""
    seed: int
    """Seed used by ``walter scene build``."""
    layout: LayoutConfig
    """Walkway and object placement."""
    templates: dict[str, Path]
    """Template kind (ground, walkway, litter, obstacle) -> MJCF file."""


def preset_names() -> list[str]:
    """Names of the shipped presets (``assets/presets/*.toml``), sorted."""
    return sorted(p.stem for p in PRESETS_DIR.glob("*.toml"))


def resolve_spec_path(spec: str | Path) -> Path:
    """A TOML path, or the name of a shipped preset → the spec file's path."""
    text = str(spec)
    if text in preset_names() and not Path(text).exists():
        return PRESETS_DIR / f"{text}.toml"
    path = Path(text)
    if not path.is_file():
        raise UserError(f"scene spec {text!r}: no such file and not a preset; "
                         f"presets: {', '.join(preset_names())}")
    return path


def _check_type(value: Any, kind: str) -> bool:
    if kind == "float":
        return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if kind == "int":
        return isinstance(value, int) and not isinstance(value, bool) and value >= 0
    if kind == "str":
        return isinstance(value, str)
    return (isinstance(value, list) and len(value) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) for v in value))


def _read_fields(path: Path, data: dict) -> tuple[dict, dict]:
    """Check keys and types; return (top-level values, LayoutConfig kwargs + templates)."""
    top: dict[str, Any] = {}
    layout: dict[str, Any] = {}
    templates: dict[str, str] = dict(DEFAULT_TEMPLATES)
    for key, value in data.items():
        if isinstance(value, dict):
            if key not in _SCHEMA or key == "":
                raise UserError(f"{path}: [{key}]: unknown section; allowed: "
                                 f"{', '.join(s for s in _SCHEMA if s)}")
            items = [(f"[{key}] {k}", key, k, v) for k, v in value.items()]
        else:
            items = [(key, "", key, value)]
        for label, section, name, val in items:
            if section == "walkway" and name == "piece":
                layout["pieces"] = _read_pieces(path, val)
                continue
            schema = _SCHEMA[section]
            if name not in schema:
                where = f"[{section}]" if section else "the top level"
                extra = ", piece (a [[walkway.piece]] list)" if section == "walkway" else ""
                raise UserError(f"{path}: {label}: unknown key; allowed in {where}: "
                                 f"{', '.join(schema)}{extra}")
            field, kind = schema[name]
            if not _check_type(val, kind):
                raise UserError(f"{path}: {label} = {val!r}: wrong type; allowed: {_ALLOWED[kind]}")
            if kind == "range" and not 0 <= val[0] <= val[1]:
                raise UserError(f"{path}: {label} = {val!r}: empty range (min > max) or "
                                 f"negative; allowed: {_ALLOWED[kind]}")
            if section == "templates":
                templates[name] = val
            elif field is None:
                top[name] = val
            else:
                layout[field] = tuple(val) if kind == "range" else float(val) if kind == "float" else val
    if "pieces" in layout:
        for key in _POLYLINE_KEYS:
            if key in layout:
                raise UserError(f"{path}: [walkway] {key}: shapes the random polyline; "
                                "allowed: either [[walkway.piece]] tables or "
                                f"{', '.join(_POLYLINE_KEYS)}, not both")
        layout.setdefault("length_m", sum(p.length_m for p in layout["pieces"]))
    return top, {"layout": layout, "templates": templates}


def _read_pieces(path: Path, value: Any) -> tuple[WalkwayPiece, ...]:
    """The ``[[walkway.piece]]`` tables as WalkwayPieces (one-line errors naming the piece)."""
    if not (isinstance(value, list) and value and all(isinstance(v, dict) for v in value)):
        raise UserError(f"{path}: [walkway] piece = {value!r}: wrong type; allowed: one or more "
                        "[[walkway.piece]] tables (kind, length_m, turn_deg)")
    pieces = []
    for i, table in enumerate(value):
        label = f"[[walkway.piece]] #{i + 1}"
        for key, val in table.items():
            if key not in _PIECE_KEYS:
                raise UserError(f"{path}: {label}: {key}: unknown key; allowed: "
                                f"{', '.join(_PIECE_KEYS)}")
            if not _check_type(val, _PIECE_KEYS[key]):
                raise UserError(f"{path}: {label}: {key} = {val!r}: wrong type; allowed: "
                                f"{_ALLOWED[_PIECE_KEYS[key]]}")
        for key in ("kind", "length_m"):
            if key not in table:
                raise UserError(f"{path}: {label}: {key} missing; allowed: kind "
                                f"({' | '.join(PIECE_KINDS)}), length_m, turn_deg")
        try:
            pieces.append(WalkwayPiece(kind=table["kind"], length_m=float(table["length_m"]),
                                       turn_deg=float(table.get("turn_deg", 0.0))))
        except ValueError as exc:
            raise UserError(f"{path}: {label}: {exc}") from None
    return tuple(pieces)


def _resolve_template(path: Path, kind: str, text: str) -> Path:
    candidate = Path(text)
    for base in ((candidate,) if candidate.is_absolute() else (path.parent / candidate,
                                                                 ASSETS_DIR / candidate)):
        if base.is_file():
            return base
    raise UserError(f"{path}: [templates] {kind} = {text!r}: no such file (relative paths "
                     f"are looked up beside the spec, then in {ASSETS_DIR}); allowed: an MJCF file")


def validate_template(kind: str, template: Path, where: str = "") -> None:
    """Raise ``ValueError`` unless ``template`` is MJCF that compiles and holds what the
    generator needs for ``kind`` (see ``TEMPLATE_NEEDS``)."""
    from dm_control import mjcf  # noqa: PLC0415  (heavy import only when validating)
    import mujoco  # noqa: PLC0415

    label = f"{where}[templates] {kind} = {str(template)!r}"
    try:
        model = mjcf.from_path(str(template))
        mujoco.MjModel.from_xml_string(model.to_xml_string(), model.get_assets())
    except Exception as exc:  # parse, schema and compile errors all mean "not valid MJCF"
        first = " ".join(str(exc).split())[:200]
        raise UserError(f"{label}: not valid MJCF ({type(exc).__name__}: {first}); "
                         "allowed: an MJCF file MuJoCo compiles") from None
    geom_name, geom_type = TEMPLATE_NEEDS[kind]
    geom = model.find("geom", geom_name)
    if geom is None:
        raise UserError(f"{label}: has no geom named {geom_name!r}; allowed: a template "
                         f"with a geom name=\"{geom_name}\"" + (f" type=\"{geom_type}\"" if geom_type else ""))
    if geom_type and (geom.type or "sphere") != geom_type:
        raise UserError(f"{label}: geom {geom_name!r} has type {geom.type!r}; allowed: "
                         f"type=\"{geom_type}\"")
    if kind == "walkway" and geom.size is not None and len(geom.size) > 2 \
            and not geom.size[2] >= MIN_THICKNESS_M:
        raise UserError(f"{label}: geom {geom_name!r} half thickness (third size value) "
                        f"{geom.size[2]:g} m; allowed: >= {MIN_THICKNESS_M:g} m")


def load_spec(spec: str | Path, *, check_templates: bool = True) -> SceneSpec:
    """Read and validate a spec (a TOML path or a preset name); see module docstring."""
    path = resolve_spec_path(spec)
    try:
        data = tomllib.loads(path.read_bytes().decode("utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{path}: not valid TOML ({exc})") from None
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: not UTF-8 text (byte {exc.start}); a scene spec is a "
                        "UTF-8 TOML file") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    top, rest = _read_fields(path, data)
    if top.get("seed", 0) > MAX_SEED:
        raise UserError(f"{path}: seed = {top['seed']}: must be an integer in 0..{MAX_SEED}")
    try:
        layout = LayoutConfig(**rest["layout"])
    except ValueError as exc:
        msg = str(exc)
        for section, keys in _SCHEMA.items():  # name the spec key, not the config field
            for key, (field, _) in keys.items():
                if field and msg.startswith(f"{field}="):
                    msg = f"[{section}] {key}" + msg[len(field):]
        if msg.startswith("pieces="):
            msg = "[[walkway.piece]] " + msg[len("pieces="):]
        raise UserError(f"{path}: {msg}") from None
    try:
        check_placement(layout)
    except UserError as exc:
        raise UserError(f"{path}: [objects] {exc}") from None
    templates = {k: _resolve_template(path, k, v) for k, v in rest["templates"].items()}
    if check_templates:
        for kind, template in templates.items():
            validate_template(kind, template, where=f"{path}: ")
    return SceneSpec(name=path.stem, path=path, description=top.get("description", ""),
                     seed=top.get("seed", 0), layout=layout, templates=templates)


def layout_rng(seed: int) -> np.random.Generator:
    """The layout generator for a spec's seed."""
    return np.random.default_rng(seed)

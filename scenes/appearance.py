"""How a scene's templates look, and the visual routines' colour classes derived from that.

``vision_config(spec)`` compiles each template once (MuJoCo), reads the effective colour of
the geom the generator uses (``ground``, ``segment``, ``shape``: its ``rgba`` unless that is
MuJoCo's default, else its material's) and the prop shape's size, and hands them to
:func:`modules.vision.appearance.vision_config`, which derives the routines' thresholds
and refuses colours the routines cannot separate. One home: the templates are the only
place a scene's colours are written down.
"""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from modules.errors import UserError
from modules.vision import appearance as vision_appearance
from modules.vision.routines import VisionConfig
from scenes.spec import TEMPLATE_NEEDS, SceneSpec, load_spec

_DEFAULT_RGBA = (0.5, 0.5, 0.5, 1.0)  # MuJoCo's geom rgba default: the material's colour shows


def template_look(kind: str, template: Path, label: str) -> vision_appearance.Look:
    """The :class:`~modules.vision.appearance.Look` of template ``kind``'s generator geom."""
    import mujoco  # noqa: PLC0415
    from dm_control import mjcf  # noqa: PLC0415

    root = mjcf.from_path(str(template))
    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), root.get_assets())
    name = TEMPLATE_NEEDS[kind][0]
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
    if g < 0:
        raise UserError(f"{label}: has no geom named {name!r}")
    rgba = tuple(float(c) for c in model.geom_rgba[g])
    mat = int(model.geom_matid[g])
    if mat >= 0 and np.allclose(rgba, _DEFAULT_RGBA):
        rgba = tuple(float(c) for c in model.mat_rgba[mat])
        if (np.asarray(model.mat_texid[mat]) >= 0).any():
            mat_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_MATERIAL, mat)
            raise UserError(f"{label}: geom {name!r} has the textured material {mat_name!r}: "
                            "the routines' colour classes come from a colour; allowed: an "
                            "untextured material or a geom rgba")
    if rgba[3] < 0.99:
        raise UserError(f"{label}: geom {name!r} rgba alpha {rgba[3]:g}: the routines need "
                        "opaque surfaces; allowed: alpha 1")
    radius = height = None
    if kind in ("litter", "obstacle"):
        radius, height = _footprint(model, g)
    return vision_appearance.Look(rgba=rgba, label=label, radius_m=radius, height_m=height)


def _footprint(model, g: int) -> tuple[float | None, float | None]:
    """(radius_m, top height_m) of a prop's shape geom (template frame), or Nones."""
    import mujoco  # noqa: PLC0415

    t, size, z = int(model.geom_type[g]), model.geom_size[g], float(model.geom_pos[g][2])
    geom = mujoco.mjtGeom
    if t == geom.mjGEOM_CYLINDER:
        return float(size[0]), z + float(size[1])
    if t == geom.mjGEOM_CAPSULE:
        return float(size[0]), z + float(size[1] + size[0])
    if t == geom.mjGEOM_SPHERE:
        return float(size[0]), z + float(size[0])
    if t in (geom.mjGEOM_BOX, geom.mjGEOM_ELLIPSOID):
        return float(0.5 * (size[0] + size[1])), z + float(size[2])
    return None, None  # meshes etc.: the routine's default size


@functools.lru_cache(maxsize=32)
def _cached(spec_path: str, templates: tuple, width_m: float) -> VisionConfig:
    labels = {kind: f"{spec_path}: [templates] {kind} = {str(path)!r}" for kind, path in templates}
    paths = dict(templates)
    looks = {kind: template_look(kind, paths[kind], labels[kind]) for kind in paths}
    return vision_appearance.vision_config({k: looks[k] for k in ("litter", "obstacle")},
                                           looks["ground"], looks["walkway"], width_m)


def vision_config(spec: SceneSpec | str | Path) -> VisionConfig:
    """The routines' configs for a scene (a SceneSpec, preset name or TOML path);
    ``UserError`` (one line: template, colour, reason) if perception could not separate
    its colours."""
    spec = spec if isinstance(spec, SceneSpec) else load_spec(spec)
    templates = tuple(sorted((k, Path(v)) for k, v in spec.templates.items()))
    return _cached(str(spec.path), templates, float(spec.layout.width_m))

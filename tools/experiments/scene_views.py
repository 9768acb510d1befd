"""What perception sees in a scene: a walk along it with the visual routines on (silent).

``walk_views(env, vision, ...)`` steers the avatar along the walkway (back towards the
centre line, with the body's heading noise), and at evenly spaced steps renders the
egocentric frame at perception's resolution, runs the three routines with the scene's
colour classes and takes the ground truth of what is visible (``eval_vision.visible_truth``).
``walter scene build`` draws them as ``views.png`` (detections, fitted walkway edges,
estimated and true states per frame), so an author sees at once whether a new prop is
detected and how well a curved walkway is fitted.

``scene_geoms(env)`` lists the geoms of the built scene (ground, walkway pieces, each prop,
the humanoid at its start) as world-frame primitives with their rendered colour, and
``eye_pose(env, ...)`` the egocentric camera's pose and intrinsics: what ``walter scene
view`` logs to Rerun (``tools.recording.scene``).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from modules.constants import ACTIONS_DEG


def steer_to_centre(env) -> int:
    """The action steering back to the walkway's centre line (ground truth)."""
    off, head = env.task.ground_truth(env.physics)["walkway"]
    want = np.rad2deg(-0.6 * head - 0.25 * off)
    return int(np.argmin(np.abs(np.asarray(ACTIONS_DEG) - want)))


def walk_views(env, vision, *, frames: int = 8, steps: int = 240, width: int = 128,
               height: int = 96, poses: list | None = None) -> list[tuple]:
    """[(rgb, {routine: Measurement}, truth, tag)] of ``frames`` frames over ``steps`` steps
    of a reset ``env`` (looking ahead). ``vision``: a ``modules.vision.VisualRoutines``.
    ``poses``: if given, one :class:`EyePose` per frame (the step, where the eye and the
    avatar were) is appended to it."""
    from avatar.camera import EgoCamera, apply_fast_render_settings  # noqa: PLC0415
    from tools.experiments.eval_vision import prop_geoms, visible_truth  # noqa: PLC0415
    from tools.experiments.render import camera_in_ground  # noqa: PLC0415

    steps = min(steps, env.task.config.episode_steps - 1)
    at = set(np.linspace(0, steps, frames).round().astype(int).tolist())
    apply_fast_render_settings(env.physics.model)
    cam = EgoCamera(env.physics, env.task.avatar, width=width, height=height,
                    segmentation=True)
    names = [env.physics.model.id2name(g, "geom") or "" for g in range(env.physics.model.ngeom)]
    geoms = {k: prop_geoms(env, k) for k in ("litter", "obstacle")}
    geoms["walkway"] = np.array([g for g, n in enumerate(names) if n.startswith("walkway/")], int)
    items = []
    try:
        for t in range(steps + 1):
            if t in at:
                env.task.avatar.look_ahead(env.physics)
                rgb = cam.render()
                ms = vision.measure_all(rgb, cam.intrinsics(),
                                        *camera_in_ground(cam, env.task.avatar, env.physics))
                truth = visible_truth(env, cam.render_segmentation(), geoms)
                x, y = env.task.avatar.xy(env.physics)
                items.append((rgb, ms, truth, f"step {t} at ({x:.0f}, {y:.0f}) m"))
                if poses is not None:
                    poses.append(_pose(env, cam, t))
            env.step(steer_to_centre(env))
    finally:
        cam.close()
    return items


@dataclasses.dataclass(frozen=True)
class EyePose:
    """Where the egocentric camera was: ``position`` (3,) and ``rotation`` (3, 3)
    world-from-camera (MuJoCo camera axes: x right, y up, looking along -z), its
    ``intrinsics`` (``EgoCamera.intrinsics``), the avatar's ground ``xy`` (2,) and
    ``heading_rad``, at decision ``step``."""

    step: int
    position: np.ndarray
    rotation: np.ndarray
    intrinsics: dict
    xy: np.ndarray
    heading_rad: float


def _pose(env, cam, step: int) -> EyePose:
    avatar, physics = env.task.avatar, env.physics
    position, rotation = cam.pose_world()
    return EyePose(step=step, position=position, rotation=rotation, intrinsics=cam.intrinsics(),
                   xy=np.asarray(avatar.xy(physics), float).copy(),
                   heading_rad=float(avatar.heading_rad(physics)))


def eye_pose(env, *, width: int, height: int) -> EyePose:
    """The egocentric camera's pose now (``scenes.export.render_ego``'s camera), step 0."""
    from avatar.camera import EgoCamera  # noqa: PLC0415

    cam = EgoCamera(env.physics, env.task.avatar, width=width, height=height)
    try:
        return _pose(env, cam, 0)
    finally:
        cam.close()


GEOM_TYPES = {0: "plane", 2: "sphere", 3: "capsule", 4: "ellipsoid", 5: "cylinder", 6: "box",
              7: "mesh"}
"""MuJoCo ``mjtGeom`` values of the primitives the scene logs (height fields and SDFs are
not drawn)."""
VISIBLE_GROUPS = 3
"""Geom groups 0..2 are the ones MuJoCo's viewers (and ``scenes.export``) show."""


@dataclasses.dataclass(frozen=True)
class Geoms:
    """Geoms of one type, world frame: ``size`` (n, 3) MuJoCo's geom size (box/ellipsoid
    half extents; cylinder/capsule radius, half length; sphere radius; plane half x, y),
    ``position`` (n, 3), ``rotation`` (n, 3, 3) world-from-geom, ``rgba`` (n, 4) in 0..1
    (the geom's rgba, or its material's where the geom keeps MuJoCo's default — the rule
    of ``scenes.appearance``), ``ids`` (n,) geom ids; for meshes ``meshes`` holds
    (vertices (v, 3) world, triangles (f, 3)) per geom."""

    type: str
    ids: np.ndarray
    size: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    rgba: np.ndarray
    meshes: tuple = ()


def geom_rgba(model, ids: np.ndarray) -> np.ndarray:
    """(n, 4) rendered colour of geoms ``ids``: the geom's rgba, or its material's when
    the geom keeps MuJoCo's default rgba (as ``scenes.appearance.template_look``)."""
    from scenes.appearance import _DEFAULT_RGBA  # noqa: PLC0415  (the rule's one constant)

    ids = np.asarray(ids, int)
    rgba = np.array(model.geom_rgba[ids], dtype=np.float64).reshape(-1, 4)
    mat = np.asarray(model.geom_matid[ids]).reshape(-1)
    use = (mat >= 0) & np.all(np.isclose(rgba, _DEFAULT_RGBA), axis=1)
    rgba[use] = model.mat_rgba[mat[use]]
    return rgba


def geoms_by_type(physics, ids) -> dict[str, Geoms]:
    """{type name: Geoms} of the visible geoms among ``ids`` (see :data:`GEOM_TYPES`)."""
    model, data = physics.model, physics.data
    ids = np.asarray(ids, int).reshape(-1)
    ids = ids[(np.asarray(model.geom_group[ids]) < VISIBLE_GROUPS)
              & (np.asarray(model.geom_rgba[ids]).reshape(-1, 4)[:, 3] > 0)]
    out = {}
    for code, name in GEOM_TYPES.items():
        sel = ids[np.asarray(model.geom_type[ids]) == code]
        if not sel.size:
            continue
        position = np.array(data.geom_xpos[sel], dtype=np.float64).reshape(-1, 3)
        rotation = np.array(data.geom_xmat[sel], dtype=np.float64).reshape(-1, 3, 3)
        meshes = ()
        if name == "mesh":
            meshes = tuple(_mesh(model, int(g), p, r) for g, p, r in zip(sel, position, rotation))
        out[name] = Geoms(type=name, ids=sel, size=np.array(model.geom_size[sel], float).reshape(-1, 3),
                          position=position, rotation=rotation, rgba=geom_rgba(model, sel),
                          meshes=meshes)
    return out


def _mesh(model, g: int, position: np.ndarray, rotation: np.ndarray) -> tuple:
    m = int(model.geom_dataid[g])
    v0, nv = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
    f0, nf = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
    verts = np.asarray(model.mesh_vert[v0:v0 + nv], float) @ rotation.T + position
    return verts, np.asarray(model.mesh_face[f0:f0 + nf], np.uint32)


@dataclasses.dataclass(frozen=True)
class SceneGeoms:
    """The built scene as primitives: ``ground``, ``walkway`` and ``avatar`` ({type:
    Geoms}), and one {type: Geoms} per prop of ``litter`` / ``obstacle`` in layout order."""

    ground: dict
    walkway: dict
    avatar: dict
    litter: list
    obstacle: list


def scene_geoms(env) -> SceneGeoms:
    """The geoms of a reset walkway ``env`` by part (the humanoid where it is now)."""
    from tools.experiments.eval_vision import prop_geoms  # noqa: PLC0415

    model = env.physics.model
    names = [model.id2name(g, "geom") or "" for g in range(model.ngeom)]

    def prefixed(prefix: str) -> np.ndarray:
        return np.array([g for g, n in enumerate(names) if n.startswith(prefix)], int)

    props = {}
    for kind, n in (("litter", len(env.task.arena.layout.litter_xy)),
                    ("obstacle", len(env.task.arena.layout.obstacle_xy))):
        ids, owner = prop_geoms(env, kind)
        props[kind] = [geoms_by_type(env.physics, ids[owner == i]) for i in range(n)]
    return SceneGeoms(ground=geoms_by_type(env.physics, prefixed("ground/")),
                      walkway=geoms_by_type(env.physics, prefixed("walkway/")),
                      avatar=geoms_by_type(env.physics, prefixed("walker/")),
                      litter=props["litter"], obstacle=props["obstacle"])

"""The Rerun recording of ``walter scene view``: a built scene in 3-D, its top view and
what the avatar sees.

Entities (world frame, z up, metres; ``step`` = decision step of the walk ``views.png``
samples):

    world/scene/ground/<type>            the ground plane (a quad, its colour)
    world/scene/walkway/<type>           one box per walkway piece (boxes), the bend
                                         fillers (cylinders); any type a template uses
    world/scene/litter/<i>/<type>        each prop's geoms in their own colour and shape
    world/scene/obstacle/<i>/<type>
    world/avatar/body/<type>             the humanoid's visible geoms at the start
    world/avatar/start                   start position and heading (an arrow)
    world/ego (+ /image)                 the egocentric camera at the start (pinhole) and
                                         ego.png in its frustum
    world/walk/eye (+ /image)            the walk's eye poses and frames (``step``)
    world/walk/path, world/walk/heading  the walk's avatar positions so far, its heading
    top                                  top.png (PNG, metric scale bars)
    ego                                  ego.png as a flat image
    views/frame                          each views.png tile, annotated (``step``)
    views/sheet                          views.png

``<type>`` is one of box, cylinder, capsule, sphere, ellipsoid, mesh, plane
(``tools.experiments.scene_views.GEOM_TYPES``). Images are stored as PNG: lossless, so
the recording holds exactly the pixels ``walter scene build`` writes.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from tools.recording.sink import RerunSink

APPLICATION_ID = "walter_scene"
"""Rerun application id of scene recordings (``walter replay`` picks their layout by it)."""
START_COLOR = (1.0, 0.55, 0.10, 1.0)


def scene_blueprint(*, compact: bool = False, eye: tuple | None = None) -> rrb.Blueprint:
    """Layout: the 3-D scene (left), the top view and the egocentric views (right).

    ``compact``: collapse the time panel (screenshots); ``eye``: (position, look_target)
    of the 3-D view's camera, world frame.
    """
    eye_controls = None if eye is None else rrb.EyeControls3D(
        kind="Orbital", position=eye[0], look_target=eye[1], eye_up=(0, 0, 1))
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="scene", eye_controls=eye_controls),
            rrb.Vertical(
                rrb.Spatial2DView(origin="top", name="top view"),
                rrb.Tabs(
                    rrb.Spatial2DView(origin="ego", name="egocentric (start)"),
                    rrb.Spatial2DView(origin="views/frame", name="walk: what perception makes of it"),
                    rrb.Spatial2DView(origin="world/walk/eye", name="walk: eye"),
                    rrb.Spatial2DView(origin="views/sheet", name="views.png")),
                row_shares=[1, 1]),
            column_shares=[3, 2]),
        rrb.TimePanel(timeline="step", play_state="paused",
                      state="collapsed" if compact else None),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))


def _png(rgb: np.ndarray) -> rr.EncodedImage:
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"image: must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    ok, buf = cv2.imencode(".png", rgb[..., ::-1])
    if not ok:
        raise ValueError("image: PNG encoding failed")
    return rr.EncodedImage(contents=buf.tobytes(), media_type="image/png")


def _xyzw(rotation: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions x, y, z, w of rotation matrices (n, 3, 3)."""
    import scipy.spatial.transform as sst  # noqa: PLC0415

    return sst.Rotation.from_matrix(rotation).as_quat()


def _u8(rgba: np.ndarray) -> np.ndarray:
    return np.clip(np.round(np.asarray(rgba) * 255), 0, 255).astype(np.uint8)


def log_geoms(rec: rr.RecordingStream, path: str, by_type: dict) -> None:
    """Log ``{type: scene_views.Geoms}`` under ``path/<type>``, one instance per geom."""
    for name, g in by_type.items():
        colors, entity = _u8(g.rgba), f"{path}/{name}"
        if name == "box":
            rec.log(entity, rr.Boxes3D(half_sizes=g.size, centers=g.position,
                                       quaternions=_xyzw(g.rotation), colors=colors,
                                       fill_mode="solid"), static=True)
        elif name == "cylinder":
            rec.log(entity, rr.Cylinders3D(radii=g.size[:, 0], lengths=2 * g.size[:, 1],
                                           centers=g.position, quaternions=_xyzw(g.rotation),
                                           colors=colors, fill_mode="solid"), static=True)
        elif name == "capsule":
            # Rerun's capsule runs from its translation along +z for its length
            start = g.position - g.rotation[:, :, 2] * g.size[:, 1:2]
            rec.log(entity, rr.Capsules3D(radii=g.size[:, 0], lengths=2 * g.size[:, 1],
                                          translations=start, quaternions=_xyzw(g.rotation),
                                          colors=colors, fill_mode="solid"), static=True)
        elif name in ("sphere", "ellipsoid"):
            half = np.repeat(g.size[:, :1], 3, axis=1) if name == "sphere" else g.size
            rec.log(entity, rr.Ellipsoids3D(half_sizes=half, centers=g.position,
                                            quaternions=_xyzw(g.rotation), colors=colors,
                                            fill_mode="solid"), static=True)
        elif name == "plane":
            corners = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
            verts = np.concatenate([
                (corners * [s[0], s[1], 0]) @ r.T + p
                for s, p, r in zip(g.size, g.position, g.rotation)])
            tris = np.concatenate([np.array([[0, 1, 2], [0, 2, 3]]) + 4 * i
                                   for i in range(len(g.size))]).astype(np.uint32)
            rec.log(entity, rr.Mesh3D(vertex_positions=verts, triangle_indices=tris,
                                      vertex_colors=np.repeat(colors, 4, axis=0)), static=True)
        elif name == "mesh":
            verts, tris, vcol, base = [], [], [], 0
            for (v, f), c in zip(g.meshes, colors):
                verts.append(v), tris.append(f + base), vcol.append(np.repeat(c[None], len(v), 0))
                base += len(v)
            rec.log(entity, rr.Mesh3D(vertex_positions=np.concatenate(verts),
                                      triangle_indices=np.concatenate(tris),
                                      vertex_colors=np.concatenate(vcol)), static=True)
        else:
            raise ValueError(f"geom type {name!r}: not drawn")


def _log_eye(rec: rr.RecordingStream, entity: str, pose, *, static: bool = False) -> None:
    """The camera's pose and pinhole (MuJoCo camera axes = Rerun's RUB)."""
    k = pose.intrinsics
    rec.log(entity, rr.Transform3D(translation=pose.position, mat3x3=pose.rotation),
            static=static)
    rec.log(entity, rr.Pinhole(focal_length=[k["fx"], k["fy"]], principal_point=[k["cx"], k["cy"]],
                               width=k["width"], height=k["height"],
                               camera_xyz=rr.ViewCoordinates.RUB, image_plane_distance=0.5),
            static=static)


def write_scene_recording(path: str | Path, *, geoms, top: np.ndarray, ego: np.ndarray,
                          ego_pose, walk: list[tuple] = (), tiles: list[np.ndarray] = (),
                          sheet: np.ndarray | None = None, description: str = "",
                          recording_id: str | None = None) -> None:
    """Write the scene recording to ``path`` (an ``.rrd``; atomically, via ``RerunSink``).

    Args:
        geoms: ``scene_views.SceneGeoms`` of the built scene (humanoid at its start).
        top, ego: top.png and ego.png as (H, W, 3) uint8 RGB.
        ego_pose: ``scene_views.EyePose`` of ego.png's camera (the start).
        walk: [(rgb, EyePose)] of the walk's frames; tiles: the same frames annotated
            (views.png's tiles), one per frame; sheet: views.png (or None).
        description: shown as the recording's ``scene`` text document.
        recording_id: Rerun recording id (a random one when None).
    """
    if tiles and len(tiles) != len(walk):
        raise ValueError(f"tiles: {len(tiles)} for {len(walk)} walk frames")
    with RerunSink(Path(path), application_id=APPLICATION_ID, recording_id=recording_id,
                   blueprint=scene_blueprint(), run_styles=False) as sink:
        rec = sink.rec
        if description:
            rec.log("scene", rr.TextDocument(description), static=True)
        log_geoms(rec, "world/scene/ground", geoms.ground)
        log_geoms(rec, "world/scene/walkway", geoms.walkway)
        for kind in ("litter", "obstacle"):
            for i, by_type in enumerate(getattr(geoms, kind)):
                log_geoms(rec, f"world/scene/{kind}/{i}", by_type)
        log_geoms(rec, "world/avatar/body", geoms.avatar)
        xy, h = ego_pose.xy, ego_pose.heading_rad
        rec.log("world/avatar/start", rr.Arrows3D(
            origins=[[xy[0], xy[1], 0.05]], vectors=[[np.cos(h), np.sin(h), 0.0]],
            colors=[_u8(START_COLOR)], radii=0.04, labels=["start"]), static=True)
        rec.log("top", _png(top), static=True)
        rec.log("ego", _png(ego), static=True)
        _log_eye(rec, "world/ego", ego_pose, static=True)
        rec.log("world/ego/image", _png(ego), static=True)
        if sheet is not None:
            rec.log("views/sheet", _png(sheet), static=True)
        path_xyz = []
        for j, (rgb, pose) in enumerate(walk):
            sink.set_time(step=pose.step)
            _log_eye(rec, "world/walk/eye", pose)
            rec.log("world/walk/eye/image", _png(rgb))
            if tiles:
                rec.log("views/frame", _png(tiles[j]))
            path_xyz.append([pose.xy[0], pose.xy[1], 0.03])
            if len(path_xyz) >= 2:
                rec.log("world/walk/path", rr.LineStrips3D([path_xyz], colors=[_u8(START_COLOR)],
                                                           radii=0.03))
            rec.log("world/walk/heading", rr.Arrows3D(
                origins=[path_xyz[-1]], vectors=[[np.cos(pose.heading_rad),
                                                 np.sin(pose.heading_rad), 0.0]],
                colors=[_u8(START_COLOR)], radii=0.03))



def eye_behind_start(rrd: str | Path) -> tuple | None:
    """3-D camera behind, left of and above the avatar's start, looking along the walkway."""
    from tools.recording.read import read_rrd  # noqa: PLC0415

    rec = read_rrd(rrd)
    _, origins = rec.values("world/avatar/start", "Arrows3D:origins", None)
    _, vectors = rec.values("world/avatar/start", "Arrows3D:vectors", None)
    if not origins or not vectors:
        return None
    root = np.asarray(origins[-1], float).reshape(-1, 3)[0, :2]
    forward = np.asarray(vectors[-1], float).reshape(-1, 3)[0, :2]
    forward /= max(np.linalg.norm(forward), 1e-9)
    left = np.array([-forward[1], forward[0]])
    position = np.append(root - 5.0 * forward + 2.5 * left, 3.5)
    target = np.append(root + 6.0 * forward, 0.3)
    return position.tolist(), target.tolist()

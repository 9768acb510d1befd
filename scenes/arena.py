"""The sidewalk arena: grass ground, a polyline walkway, litter and obstacles.

``SidewalkArena.regenerate(random_state)`` draws a new :class:`scenes.layout.Layout`
and rebuilds the MJCF (walkway pieces, prop placements) with ``dm_control.mjcf``; the
walkway task calls it from ``initialize_episode_mjcf`` so each episode has a fresh scene.
"""
from __future__ import annotations

import math

import numpy as np
from dm_control import composer, mjcf

from modules.errors import UserError
from modules.frames import wrap_angle
from scenes import layout as layout_lib
from scenes.props import Prop, PropPool
from scenes.spec import SceneSpec, load_spec

_GROUND_MARGIN_M = 30.0
_BEND_EPS_RAD = 1e-6


def _yaw_quat(yaw_rad: float) -> np.ndarray:
    return np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])

def walkway_pieces(layout: layout_lib.Layout, half_thickness_m: float):
    """The walkway's geoms for ``layout`` — the one home of their geometry, used by the
    per-episode arena and the pooled scene alike.

    Returns ``(segments, bends)``: one box per centre-line piece, ``(name "segment_i",
    half-size [length / 2, width / 2, half thickness], centre position, yaw)``, and one
    cylinder per inner vertex filling the bend, ``(name "bend_i", size [width / 2, half
    thickness], position, bent)`` where ``bent`` says the heading turns there (a straight
    vertex needs no cylinder).
    """
    half_w = layout.width_m / 2
    pts = layout.centerline
    segments, yaws = [], []
    for i, (a, b) in enumerate(zip(pts[:-1], pts[1:])):
        d = b - a
        yaw = math.atan2(d[1], d[0])
        yaws.append(yaw)
        mid = (a + b) / 2
        segments.append((f"segment_{i}", [np.linalg.norm(d) / 2, half_w, half_thickness_m],
                         [mid[0], mid[1], half_thickness_m], yaw))
    bends = [(f"bend_{i}", [half_w, half_thickness_m], [pts[i][0], pts[i][1], half_thickness_m],
              abs(wrap_angle(yaws[i] - yaws[i - 1])) > _BEND_EPS_RAD)
             for i in range(1, len(pts) - 1)]
    return segments, bends



def _template_geom(model: mjcf.RootElement, name: str) -> dict:
    """Attributes of the template geom ``name`` to copy onto generated geoms; removes it."""
    proto = model.find("geom", name)
    attrs = dict(proto.get_attributes())
    for key in ("name", "type", "size", "pos", "quat", "euler", "axisangle", "xyaxes",
                "zaxis", "fromto"):
        attrs.pop(key, None)
    thickness = float(proto.size[2]) if proto.size is not None and len(proto.size) > 2 else 0.005
    proto.remove()
    return {"attrs": attrs, "half_thickness_m": thickness}


class SidewalkArena(composer.Arena):
    """A procedural sidewalk regenerated per episode from a :class:`SceneSpec`."""

    def _build(self, spec: SceneSpec | str | None = None, name: str = "sidewalk") -> None:  # noqa: D417
        """Args: spec: a SceneSpec, a preset name or a TOML path (default: "default")."""
        super()._build(name=name)
        self._spec = spec if isinstance(spec, SceneSpec) else load_spec(spec or "default")
        templates = self._spec.templates
        self._ground = mjcf.from_path(str(templates["ground"]))
        self._ground_frame = self._mjcf_root.attach(self._ground)
        self._walkway = mjcf.from_path(str(templates["walkway"]))
        self._segment = _template_geom(self._walkway, "segment")
        self._mjcf_root.attach(self._walkway)
        self._pools = {kind: PropPool(templates[kind], kind) for kind in ("litter", "obstacle")}
        self._props: dict[str, list[Prop]] = {"litter": [], "obstacle": []}
        self._frames: dict[str, list] = {"litter": [], "obstacle": []}
        self._pieces: list = []
        visual = self._mjcf_root.visual
        visual.headlight.ambient = (0.3, 0.3, 0.3)
        visual.headlight.diffuse = (0.3, 0.3, 0.3)
        visual.headlight.specular = (0.0, 0.0, 0.0)
        visual.map.znear = 0.01
        visual.map.zfar = 200.0
        self._mjcf_root.statistic.extent = 10.0  # fixes znear/zfar scale for any scene size
        self._layout: layout_lib.Layout | None = None
        self._fixed_layout: layout_lib.Layout | None = None
        try:
            self.regenerate(np.random.RandomState(self._spec.seed))
        except UserError as exc:  # e.g. objects that cannot be placed: name the spec
            raise UserError(f"{self._spec.path}: {exc}") from None

    # --- regeneration ----------------------------------------------------------------
    def regenerate(self, random_state: np.random.RandomState) -> None:
        """Draw a new layout from ``random_state`` and rebuild walkway and props.

        With a fixed layout (``fix_layout``) that layout is rebuilt instead.
        """
        rng = np.random.default_rng(random_state.randint(0, 2**32, size=4))
        layout = self._fixed_layout or layout_lib.generate_layout(self._spec.layout, rng)
        self.set_layout(layout)

    def fix_layout(self, layout: layout_lib.Layout | None) -> None:
        """Use ``layout`` for every following episode (``None``: draw one per episode)."""
        self._fixed_layout = layout
        if layout is not None:
            self.set_layout(layout)

    def set_layout(self, layout: layout_lib.Layout) -> None:
        """Rebuild the MJCF for a given layout (walkway pieces, ground, prop frames)."""
        self._layout = layout
        self._build_walkway(layout)
        lo, hi = layout.bounds(margin_m=_GROUND_MARGIN_M)
        ground = self._ground.find("geom", "ground")
        ground.size = [(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2,
                       ground.size[2] if ground.size is not None and len(ground.size) > 2 else 0.1]
        self._ground_frame.pos = [(hi[0] + lo[0]) / 2, (hi[1] + lo[1]) / 2, 0.0]
        for kind, xy in (("litter", layout.litter_xy), ("obstacle", layout.obstacle_xy)):
            for prop in self._props[kind]:
                prop.detach()
            self._props[kind] = self._pools[kind].take(len(xy))
            self._frames[kind] = []
            for prop, p in zip(self._props[kind], xy):
                frame = self.attach(prop)
                frame.pos = [p[0], p[1], 0.0]
                self._frames[kind].append(frame)

    def _build_walkway(self, layout: layout_lib.Layout) -> None:
        for geom in self._pieces:
            geom.remove()
        self._pieces = []
        attrs = self._segment["attrs"]
        segments, bends = walkway_pieces(layout, self._segment["half_thickness_m"])
        for name, size, pos, yaw in segments:
            self._pieces.append(self._walkway.worldbody.add(
                "geom", name=name, type="box", size=size, pos=pos, quat=_yaw_quat(yaw), **attrs))
        for name, size, pos, bent in bends:
            if bent:
                self._pieces.append(self._walkway.worldbody.add(
                    "geom", name=name, type="cylinder", size=size, pos=pos, **attrs))

    # --- accessors -------------------------------------------------------------------
    @property
    def spec(self) -> SceneSpec:
        return self._spec

    @property
    def layout(self) -> layout_lib.Layout:
        """The current layout (world frame)."""
        return self._layout

    def props(self, kind: str) -> list[Prop]:
        """The attached props of ``kind`` ("litter" or "obstacle"), in layout order."""
        return list(self._props[kind])

    def prop_frames(self, kind: str) -> list:
        """Attachment frames (bodies) of the props of ``kind``, in layout order."""
        return list(self._frames[kind])

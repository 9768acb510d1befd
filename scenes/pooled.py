"""The sidewalk compiled once: props pooled and moved, no recompile per episode.

``SidewalkArena.set_layout`` rebuilds the MJCF for every layout (props detached and
re-attached, walkway pieces re-created), which costs a recompile (~0.3 s) per episode.
``PooledArena`` builds the MJCF once with the most props and walkway pieces a layout of
its spec can need; ``apply(physics, layout)`` then moves them in the compiled model:
the layout's props to their places, the spare ones 10 m below the ground (out of sight:
the opaque ground covers every point under the scene), the walkway pieces and bend
discs to the layout's centre line, the ground plane to its bounds. The numbers written
are the ones the MJCF compiler would produce from ``SidewalkArena``'s attributes
(tests/scenes/test_pooled.py compares the compiled models field by field).

``PooledScene`` is that arena with the avatar attached (no task, no physics stepping):
what rendered perception renders, posed from the MuJoCo-free world (``scenes.kinematic``).
"""
from __future__ import annotations

import mujoco
import numpy as np
from dm_control import mjcf

from scenes.arena import _GROUND_MARGIN_M, SidewalkArena, _yaw_quat, walkway_pieces

HIDDEN_Z_M = -10.0
"""Height of spare props and bend discs (below the opaque ground, like collected litter)."""


class PooledArena(SidewalkArena):
    """A ``SidewalkArena`` whose MJCF holds every prop and walkway piece its spec can need."""

    def _build(self, spec=None, name: str = "sidewalk") -> None:  # noqa: D417
        self._pooled = False
        super()._build(spec, name)   # builds the spec's own first layout
        attrs, half_t = self._segment["attrs"], self._segment["half_thickness_m"]
        for geom in [g for g in self._pieces if g.name.startswith("bend_")]:
            geom.remove()   # every joint gets its disc, in joint order (hidden if straight)
            self._pieces.remove(geom)
        for i in range(1, self._spec.layout.n_pieces):
            self._pieces.append(self._walkway.worldbody.add(
                "geom", name=f"bend_{i}", type="cylinder",
                size=[self._layout.width_m / 2, half_t], pos=[0.0, 0.0, HIDDEN_Z_M], **attrs))
        self.attach_pool()
        self._pooled = True

    def attach_pool(self) -> None:
        """(Re-)attach the most props of each kind, litter then obstacles, last in the
        model (attach the walker first: ``SidewalkArena`` re-attaches props after it each
        episode, and the draw order decides pixels where surfaces meet)."""
        cfg = self._spec.layout
        for kind in ("litter", "obstacle"):
            for prop in self._props[kind]:
                prop.detach()
        for kind, count in (("litter", cfg.litter_count[1]), ("obstacle", cfg.obstacle_count[1])):
            self._props[kind] = self._pools[kind].take(count)
            self._frames[kind] = []
            for prop in self._props[kind]:
                frame = self.attach(prop)
                frame.pos = [0.0, 0.0, HIDDEN_Z_M]
                self._frames[kind].append(frame)
        self._counts = {k: len(v) for k, v in self._props.items()}

    def set_layout(self, layout) -> None:
        if getattr(self, "_pooled", False):
            raise RuntimeError("PooledArena: use apply(physics, layout) once compiled")
        super().set_layout(layout)

    def props(self, kind: str) -> list:
        return list(self._props[kind][:len(self._used(kind))])

    def prop_frames(self, kind: str) -> list:
        return list(self._frames[kind][:len(self._used(kind))])

    def _used(self, kind: str) -> np.ndarray:
        return self._layout.litter_xy if kind == "litter" else self._layout.obstacle_xy

    # --- per episode, in the compiled model ------------------------------------------------
    def bind(self, physics) -> None:
        """Prepare a compiled model for ``apply``: the compiler marks a geom whose pose
        equals its body's ("sameframe") and kinematics then ignores its own pos / quat —
        true of a straight first layout's pieces, false once they move, so unmark them."""
        ids = np.atleast_1d(physics.bind(self._pieces).element_id)
        physics.model.geom_sameframe[ids] = 0

    def apply(self, physics, layout) -> None:
        """Move props, walkway pieces and ground to ``layout`` in ``physics`` (no recompile)."""
        self._layout = layout
        centre = layout.centerline.mean(axis=0)
        for kind, xy in (("litter", layout.litter_xy), ("obstacle", layout.obstacle_xy)):
            if len(xy) > self._counts[kind]:
                raise ValueError(f"{len(xy)} {kind} objects: the pool holds {self._counts[kind]}")
            pos = np.tile([centre[0], centre[1], HIDDEN_Z_M], (self._counts[kind], 1))
            pos[:len(xy), :2], pos[:len(xy), 2] = xy, 0.0
            physics.bind(self._frames[kind]).pos = pos
        self._apply_walkway(physics, layout)
        lo, hi = layout.bounds(margin_m=_GROUND_MARGIN_M)
        ground = physics.bind(self._ground.find("geom", "ground"))
        ground.size = [(hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, ground.size[2]]
        physics.bind(self._ground_frame).pos = [(hi[0] + lo[0]) / 2, (hi[1] + lo[1]) / 2, 0.0]
        mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)

    def _apply_walkway(self, physics, layout) -> None:
        """``SidewalkArena._build_walkway``'s pieces (``walkway_pieces``), written into the
        compiled geoms; a bend cylinder where the walkway runs straight waits below the ground."""
        segments, bends = walkway_pieces(layout, self._segment["half_thickness_m"])
        pieces = {g.name: g for g in self._pieces}
        for name, size, pos, yaw in segments:
            geom = physics.bind(pieces[name])
            quat = _yaw_quat(yaw)
            mujoco.mju_normalize4(quat)   # as the compiler normalises a given quat
            geom.size = size
            geom.pos = pos
            geom.quat = quat
        for name, size, pos, bent in bends:
            geom = physics.bind(pieces[name])
            geom.size = [size[0], size[1], geom.size[2]]
            geom.pos = pos if bent else [pos[0], pos[1], HIDDEN_Z_M]

    def remove(self, physics, kind: str, index: int) -> None:
        """Move prop ``index`` (layout order) below the ground (collected litter)."""
        body = physics.bind(self._frames[kind][index])
        body.pos = [body.pos[0], body.pos[1], HIDDEN_Z_M]


class PooledScene:
    """A ``PooledArena`` with the avatar's walker attached, compiled once; nothing steps it."""

    def __init__(self, spec, avatar) -> None:
        self.arena = PooledArena(spec)
        self.avatar = avatar
        self.arena.add_free_entity(avatar.walker)
        self.arena.attach_pool()
        for light in avatar.walker.mjcf_model.find_all("light"):
            light.active = False  # as WalkwayTask: the tracking spotlight washes out the walkway
        flag = self.arena.mjcf_model.option.flag
        for name in ("gravity", "contact", "constraint", "actuation", "spring", "damper"):
            setattr(flag, name, "disable")
        self.physics = mjcf.Physics.from_mjcf_model(self.arena.mjcf_model)
        self.arena.bind(self.physics)

    def set_layout(self, layout) -> None:
        self.arena.apply(self.physics, layout)

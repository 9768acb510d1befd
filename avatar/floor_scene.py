"""A minimal world for the avatar alone: a floor plane and optional cylinder props.

Used by the avatar's tests and ``walter bench step``; the real sidewalk lives in
``scenes/``. Props mimic the project's litter/obstacle shape (vertical cylinder,
radius 0.20 m, height 0.50 m standing on the ground) in their colours.
"""
from __future__ import annotations

import numpy as np
from dm_control import mjcf
from dm_control.locomotion.arenas import floors

from avatar.camera import apply_fast_render_settings
from avatar.walker import Avatar

LITTER_RGBA = (0.85, 0.10, 0.75, 1.0)
OBSTACLE_RGBA = (0.10, 0.35, 0.95, 1.0)
PROP_RADIUS_M = 0.20
PROP_HEIGHT_M = 0.50


def build_floor_physics(avatar: Avatar, *, n_props: int = 0, rng: np.random.Generator | None = None,
                        length_m: float = 40.0, half_width_m: float = 3.0,
                        fast_render: bool = True) -> mjcf.Physics:
    """Compile a floor arena with ``avatar.walker`` attached and ``n_props`` cylinders.

    Props are placed uniformly at x in [2, length_m], |y| <= half_width_m (world, metres),
    alternating litter / obstacle colours; each is a body named ``litter_<i>`` or
    ``obstacle_<i>`` with one geom (group 0). Needs ``rng`` when ``n_props > 0``.
    Returns a dm_control ``mjcf.Physics``; call ``avatar.reset`` on it before use.
    """
    if n_props < 0:
        raise ValueError(f"n_props={n_props!r}: must be >= 0")
    if n_props and rng is None:
        raise ValueError("rng=None: an np.random.Generator is needed to place props")
    arena = floors.Floor(size=(length_m + 10.0, length_m + 10.0))
    arena.mjcf_model.visual.headlight.ambient = (0.4, 0.4, 0.4)
    arena.mjcf_model.asset.add("texture", name="sky", type="skybox", builtin="gradient",
                               rgb1=(0.55, 0.75, 0.95), rgb2=(0.85, 0.92, 1.0),
                               width=64, height=64)
    for i in range(n_props):
        kind, rgba = ("litter", LITTER_RGBA) if i % 2 else ("obstacle", OBSTACLE_RGBA)
        x = rng.uniform(2.0, length_m)
        y = rng.uniform(-half_width_m, half_width_m)
        body = arena.mjcf_model.worldbody.add("body", name=f"{kind}_{i}",
                                               pos=(x, y, PROP_HEIGHT_M / 2))
        body.add("geom", type="cylinder", size=(PROP_RADIUS_M, PROP_HEIGHT_M / 2), rgba=rgba,
                 group=0, contype=0, conaffinity=0)
    arena.add_free_entity(avatar.walker)
    if fast_render:
        apply_fast_render_settings(arena.mjcf_model)
    return mjcf.Physics.from_mjcf_model(arena.mjcf_model)

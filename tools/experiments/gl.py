"""The OpenGL backend (``MUJOCO_GL``) at the command boundary.

MuJoCo and dm_control read ``MUJOCO_GL`` once, when they are first imported, and raise on a
value they do not know. walter renders offscreen through ``mujoco.Renderer``; on the CPU
machines only ``MUJOCO_GL=egl`` works (``osmesa`` and ``glfw`` do not on the stock image).

* :func:`require_rendering` — for commands that render: one offscreen frame of a tiny
  model is rendered up front, so a backend that cannot render is a one-line ``UserError``
  naming it (and what works) before anything is written.
* :func:`without_rendering` — for commands that never render: a value MuJoCo or
  dm_control would reject is replaced by ``disable`` before they are imported, so such
  commands do not depend on ``MUJOCO_GL`` at all.
"""
from __future__ import annotations

import os
import sys
import warnings

from modules.errors import UserError

WORKS = "egl"
"""The backend walter renders with (set when ``MUJOCO_GL`` is unset)."""

# Values both mujoco (lower-cased, stripped) and dm_control (exact) accept.
_ACCEPTED = {"glfw", "on", "enable", "enabled", "true", "1", "", "egl", "osmesa",
             "off", "disable", "disabled", "false", "0"}
_checked: set[str] = set()


def _imported() -> bool:
    return "mujoco" in sys.modules or "dm_control" in sys.modules


def without_rendering() -> None:
    """Make a ``MUJOCO_GL`` value that MuJoCo / dm_control would reject harmless for a
    command that never renders (it is set to ``disable`` for this process, if they are
    not imported yet)."""
    value = os.environ.get("MUJOCO_GL")
    if value is not None and value not in _ACCEPTED and not _imported():
        os.environ["MUJOCO_GL"] = "disable"


def require_rendering() -> None:
    """Raise ``UserError`` unless ``MUJOCO_GL`` can render offscreen (checked once per
    process by rendering one 8 x 8 frame of a one-geom model)."""
    value = os.environ.get("MUJOCO_GL")
    if value in _checked:
        return
    try:
        with warnings.catch_warnings():   # glfw warns about a missing display, then fails
            warnings.simplefilter("ignore")
            _render_one_frame()
    except Exception as exc:  # noqa: BLE001 — any failure here is the backend's
        detail = " ".join(str(exc).split())[:120] or type(exc).__name__
        shown = "unset" if value is None else repr(value)
        raise UserError(f"MUJOCO_GL={shown}: offscreen rendering failed with this backend "
                        f"({type(exc).__name__}: {detail}); walter renders with "
                        f"MUJOCO_GL={WORKS} (its default when MUJOCO_GL is unset)") from None
    _checked.add(value)


def _render_one_frame() -> None:
    import mujoco  # noqa: PLC0415

    from dm_control import mujoco as _dm_mujoco  # noqa: F401, PLC0415  (reads MUJOCO_GL too)

    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='1'/></worldbody></mujoco>")
    renderer = mujoco.Renderer(model, height=8, width=8)
    try:
        renderer.update_scene(mujoco.MjData(model))
        renderer.render()
    finally:
        renderer.close()

"""Colour classes of the visual routines derived from the scene's own colours (pure numpy).

A scene's templates fix how each thing looks (``rgba`` of a geom or of its material); the
routines segment by colour, so their thresholds come from those colours and nothing else:

* a prop class (litter, obstacle) is the hue interval ``hue ± PROP_HUE_HALF_WIDTH`` with
  saturation >= ``PROP_SAT_FRACTION`` x its own and value >= ``PROP_VAL_FRACTION`` x its own
  (diffuse shading under white light scales an RGB colour: hue and saturation stay,
  value drops; the specular highlights whiten a little);
* grass is ``hue ± GRASS_HUE_HALF_WIDTH`` with saturation and value floors the same way;
* the walkway is grey: saturation <= ``WALKWAY_SAT_MAX``, value >= ``WALKWAY_VAL_FRACTION``
  x its own.

``vision_config`` refuses (``UserError``, one line naming the template, the colour and
the reason) a scene whose classes overlap: a prop too grey or too dark to segment (it
would look like the walkway, or vanish in the shade), a prop hue inside the grass class
or the other prop's class, a walkway that is not grey, grass too grey to tell from the
walkway. The sky needs no check: the object routines only look at pixels whose ray meets
the ground, the walkway routine only at edge points on the ground.

Hues here are OpenCV units (0..180 = 0..360 degrees); messages give degrees.
"""
from __future__ import annotations

import colorsys
import dataclasses

import numpy as np

from modules.errors import UserError
from modules.vision.objects import ObjectRoutineConfig
from modules.vision.routines import VisionConfig
from modules.vision.walkway import WalkwayRoutineConfig

PROP_HUE_HALF_WIDTH = 12
"""Half width of a prop's hue interval, OpenCV units (12 = 24 degrees)."""
GRASS_HUE_HALF_WIDTH = 20
"""Half width of the grass hue interval, OpenCV units (20 = 40 degrees)."""
HUE_MARGIN = 4
"""Extra hue gap (OpenCV units) required between two classes' intervals."""
PROP_SAT_FRACTION = 0.55
"""A prop pixel needs at least this fraction of the prop colour's saturation."""
PROP_VAL_FRACTION = 0.2
"""... and this fraction of its value (the shaded side of a cylinder is darker)."""
MIN_PROP_SAT = 90
"""Least saturation (0..255) of a prop colour: greyer ones look like the walkway or sky."""
MIN_PROP_VAL = 64
"""Least value (0..255) of a prop colour: darker ones vanish in the shade."""
GRASS_SAT_FRACTION = 0.4
"""A grass pixel needs at least this fraction of the grass colour's saturation."""
GRASS_VAL_FRACTION = 0.2
"""... and this fraction of its value."""
WALKWAY_SAT_MAX = 30
"""Highest saturation (0..255) of a walkway pixel (the grey class)."""
MAX_WALKWAY_SAT = 20
"""Highest saturation of the walkway colour itself (margin to ``WALKWAY_SAT_MAX``)."""
WALKWAY_VAL_FRACTION = 0.35
"""A walkway pixel needs at least this fraction of the walkway colour's value."""
MIN_WALKWAY_VAL = 48
"""Least value (0..255) of the walkway colour."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Look:
    """How one scene element looks and how big it is (from its template)."""

    rgba: tuple[float, float, float, float]
    """Effective colour, each 0..1 (the geom's rgba, else its material's)."""
    label: str
    """Names the element in messages (e.g. the spec file and template)."""
    radius_m: float | None = None
    """Props: footprint radius of the shape, metres."""
    height_m: float | None = None
    """Props: height of the shape's top above the ground, metres."""


def hsv(rgba) -> tuple[float, float, float]:
    """(hue 0..180, saturation 0..255, value 0..255) of an RGB(A) colour, OpenCV units."""
    h, s, v = colorsys.rgb_to_hsv(*(float(np.clip(c, 0.0, 1.0)) for c in rgba[:3]))
    return 180.0 * h, 255.0 * s, 255.0 * v


def hue_distance(a: float, b: float) -> float:
    """Circular distance of two hues, OpenCV units (0..90)."""
    d = abs(a - b) % 180.0
    return min(d, 180.0 - d)


def _colour(look: Look) -> str:
    h, s, v = hsv(look.rgba)
    return (f"rgba ({' '.join(f'{c:g}' for c in look.rgba)}) (hue {2 * h:.0f} deg, "
            f"saturation {s / 255:.2f}, value {v / 255:.2f})")


def _short(look: Look) -> str:
    """A label without its leading "<spec file>: " (the message names the spec once)."""
    return look.label.split(": ", 1)[-1]


def hue_interval(hue: float, half_width: int) -> tuple[int, int]:
    """(hue_min, hue_max) around ``hue``, OpenCV units; hue_min > hue_max wraps past 180."""
    centre = int(round(hue))
    return (centre - half_width) % 180, (centre + half_width) % 180


def object_class(name: str, look: Look, **overrides) -> ObjectRoutineConfig:
    """The object routine's config for a prop that looks like ``look`` (no checks)."""
    h, s, v = hsv(look.rgba)
    lo, hi = hue_interval(h, PROP_HUE_HALF_WIDTH)
    size = {k: getattr(look, k) for k in ("radius_m", "height_m") if getattr(look, k)}
    return ObjectRoutineConfig(name=name, hue_min=lo, hue_max=hi,
                               sat_min=int(round(PROP_SAT_FRACTION * s)),
                               val_min=int(round(PROP_VAL_FRACTION * v)), **size, **overrides)


def walkway_class(grass: Look, walkway: Look, width_m: float, **overrides) -> WalkwayRoutineConfig:
    """The walkway routine's config for this grass and walkway (no checks)."""
    gh, gs, gv = hsv(grass.rgba)
    _, _, wv = hsv(walkway.rgba)
    return WalkwayRoutineConfig(
        grey_sat_max=WALKWAY_SAT_MAX, grey_val_min=int(round(WALKWAY_VAL_FRACTION * wv)),
        grass_hue_min=max(0, int(round(gh)) - GRASS_HUE_HALF_WIDTH),
        grass_hue_max=min(180, int(round(gh)) + GRASS_HUE_HALF_WIDTH),
        grass_sat_min=int(round(GRASS_SAT_FRACTION * gs)),
        grass_val_min=int(round(GRASS_VAL_FRACTION * gv)), width_m=width_m, **overrides)


def check_separable(props: dict[str, Look], grass: Look, walkway: Look) -> None:
    """Raise ``UserError`` naming the element, its colour and the reason unless every
    class can be told from the others (module docstring)."""
    gh, gs, _ = hsv(grass.rgba)
    ws, wv = hsv(walkway.rgba)[1:]
    if ws > MAX_WALKWAY_SAT:
        raise UserError(f"{walkway.label}: walkway colour {_colour(walkway)}: the walkway "
                        f"routine finds a grey walkway; allowed: saturation <= "
                        f"{MAX_WALKWAY_SAT / 255:.2f}")
    if wv < MIN_WALKWAY_VAL:
        raise UserError(f"{walkway.label}: walkway colour {_colour(walkway)}: too dark to "
                        f"segment; allowed: value >= {MIN_WALKWAY_VAL / 255:.2f}")
    if GRASS_SAT_FRACTION * gs <= WALKWAY_SAT_MAX + 5:
        raise UserError(f"{grass.label}: grass colour {_colour(grass)}: cannot be told from "
                        f"the grey walkway; allowed: saturation >= "
                        f"{(WALKWAY_SAT_MAX + 6) / GRASS_SAT_FRACTION / 255:.2f}")
    names = list(props)
    for k, name in enumerate(names):
        look = props[name]
        h, s, v = hsv(look.rgba)
        where = f"{look.label}: {name} colour {_colour(look)}"
        if s < MIN_PROP_SAT:
            raise UserError(f"{where}: too grey, cannot be told from the walkway or the sky; "
                            f"allowed: saturation >= {MIN_PROP_SAT / 255:.2f}")
        if v < MIN_PROP_VAL:
            raise UserError(f"{where}: too dark to segment in the shade; allowed: value >= "
                            f"{MIN_PROP_VAL / 255:.2f}")
        gap = PROP_HUE_HALF_WIDTH + GRASS_HUE_HALF_WIDTH + HUE_MARGIN
        if hue_distance(h, gh) < gap:
            raise UserError(f"{where}: cannot be told from the grass ({_short(grass)}, hue "
                            f"{2 * gh:.0f} deg); allowed: a hue at least {2 * gap} deg from it")
        for other in names[k + 1:]:
            oh = hsv(props[other].rgba)[0]
            gap = 2 * PROP_HUE_HALF_WIDTH + HUE_MARGIN
            if hue_distance(h, oh) < gap:
                raise UserError(f"{where}: cannot be told from the {other} "
                                f"({_short(props[other])}, hue {2 * oh:.0f} deg); allowed: "
                                f"hues at least {2 * gap} deg apart")


def vision_config(props: dict[str, Look], grass: Look, walkway: Look,
                  width_m: float) -> VisionConfig:
    """The three routines' configs for a scene; ``UserError`` if its colours cannot be
    separated (``check_separable``). props: {"litter": Look, "obstacle": Look}."""
    check_separable(props, grass, walkway)
    return VisionConfig(litter=object_class("litter", props["litter"]),
                        obstacle=object_class("obstacle", props["obstacle"]),
                        walkway=walkway_class(grass, walkway, width_m))

"""The three visual routines behind one call, sharing the HSV conversion of a frame."""
from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping

import cv2
import numpy as np

from modules.constants import MODULES
from modules.perception.measurement import Measurement
from modules.vision.objects import LITTER, OBSTACLE, ObjectRoutine, ObjectRoutineConfig
from modules.vision.walkway import WalkwayRoutine, WalkwayRoutineConfig



@dataclasses.dataclass(frozen=True, kw_only=True)
class VisionConfig:
    """Configs of the three routines."""
    litter: ObjectRoutineConfig = LITTER
    """Litter routine (magenta cylinders)."""
    obstacle: ObjectRoutineConfig = OBSTACLE
    """Obstacle routine (blue cylinders)."""
    walkway: WalkwayRoutineConfig = WalkwayRoutineConfig()
    """Walkway routine (grey strip on grass)."""


class VisualRoutines:
    """litter / obstacle / walkway routines; each step usually runs only the gazed one."""

    def __init__(self, config: VisionConfig = VisionConfig()):
        self.config = config
        self.routines = {"litter": ObjectRoutine(config.litter),
                         "obstacle": ObjectRoutine(config.obstacle),
                         "walkway": WalkwayRoutine(config.walkway)}

    def measure(self, name: str, rgb: np.ndarray, intrinsics: Mapping, cam_position, cam_rot, *,
                depth: np.ndarray | None = None, heading_prior_rad: float = 0.0,
                hsv: np.ndarray | None = None, fovea_rad: float | None = None,
                field_rad: float = np.pi) -> Measurement:
        """Run routine name ("litter", "obstacle", "walkway") on one frame.

        Arguments as in ObjectRoutine.measure; depth, fovea_rad (the foveal window around
        the optical axis) and field_rad are used by the object routines only,
        heading_prior_rad by the walkway routine only.
        """
        if name not in self.routines:
            raise ValueError(f"name={name!r}: must be one of {list(self.routines)}")
        if name == "walkway":
            return self.routines[name].measure(rgb, intrinsics, cam_position, cam_rot,
                                               heading_prior_rad=heading_prior_rad, hsv=hsv)
        return self.routines[name].measure(rgb, intrinsics, cam_position, cam_rot,
                                           depth=depth, hsv=hsv, fovea_rad=fovea_rad,
                                           field_rad=field_rad)

    def measure_all(self, rgb: np.ndarray, intrinsics: Mapping, cam_position, cam_rot, *,
                    names: Iterable[str] = MODULES, depth: np.ndarray | None = None,
                    heading_prior_rad: float = 0.0) -> dict[str, Measurement]:
        """{name: Measurement} for each routine in names, one HSV conversion for all."""
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"rgb shape {rgb.shape} dtype {rgb.dtype}: must be (H, W, 3) uint8")
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        return {n: self.measure(n, rgb, intrinsics, cam_position, cam_rot, depth=depth,
                                heading_prior_rad=heading_prior_rad, hsv=hsv) for n in names}

"""Visual routines (OpenCV + numpy): egocentric RGB frame -> module measurements.

No MuJoCo import here: the routines take an image, the camera intrinsics and the
camera pose in the avatar ground frame (see camera.py for the frames).

    vision = VisualRoutines()
    m = vision.measure("litter", rgb, intrinsics, cam_position, cam_rot)
    if m.seen:                      # m.value = (distance_m, angle_rad), m.covariance (2, 2)
        state = modules.discretize.object_state(*m.value)
    w = vision.measure("walkway", rgb, intrinsics, cam_position, cam_rot,
                       heading_prior_rad=predicted_heading)   # (offset_m, heading_rad)

cam_position / cam_rot: the egocentric camera in the avatar ground frame (origin = root
projected on z = 0, x = heading, y = left, z up); from a world pose (p_w, R_w) and the
avatar (xy, heading h): cam_rot = Rz(-h) @ R_w, cam_position = Rz(-h) @ (p_w - [x, y, 0]).
"""
from modules.vision.camera import (backproject, camera_rotation, ground_range,
                                   intrinsics_from_fovy, project)
from modules.vision.draw import annotate, contact_sheet, state_text
from modules.vision.evaluate import evaluate, evaluate_arrays
from modules.perception.measurement import Measurement
from modules.vision.objects import LITTER, OBSTACLE, ObjectRoutine, ObjectRoutineConfig
from modules.vision.routines import VisionConfig, VisualRoutines
from modules.vision.walkway import WalkwayRoutine, WalkwayRoutineConfig

__all__ = ["LITTER", "OBSTACLE", "Measurement", "ObjectRoutine",
           "ObjectRoutineConfig", "VisionConfig", "VisualRoutines", "WalkwayRoutine",
           "WalkwayRoutineConfig", "annotate", "backproject", "camera_rotation",
           "contact_sheet", "evaluate", "evaluate_arrays", "ground_range",
           "intrinsics_from_fovy", "project", "state_text"]

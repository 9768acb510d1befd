"""Visual routines (OpenCV + numpy): egocentric RGB frame -> module measurements.

No MuJoCo import here: the routines take an image, the camera intrinsics and the
camera pose in the avatar ground frame (see camera.py for the frames).
"""
from modules.vision.camera import (backproject, camera_rotation, intrinsics_from_fovy,
                                   project)
from modules.vision.evaluate import evaluate, evaluate_arrays
from modules.vision.measurement import Measurement
from modules.vision.objects import LITTER, OBSTACLE, ObjectRoutine, ObjectRoutineConfig
from modules.vision.walkway import WalkwayRoutine, WalkwayRoutineConfig

__all__ = ["LITTER", "OBSTACLE", "Measurement", "ObjectRoutine", "ObjectRoutineConfig",
           "WalkwayRoutine", "WalkwayRoutineConfig", "backproject", "camera_rotation",
           "evaluate", "evaluate_arrays", "intrinsics_from_fovy", "project"]

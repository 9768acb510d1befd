"""Visual routines (OpenCV + numpy): egocentric RGB frame -> module measurements.

No MuJoCo import here: the routines take an image, the camera intrinsics and the
camera pose in the avatar ground frame (see camera.py for the frames).
"""
from modules.vision.camera import (backproject, camera_rotation, ground_range,
                                   intrinsics_from_fovy, project)
from modules.vision.draw import annotate, state_text
from modules.vision.evaluate import evaluate, evaluate_arrays
from modules.vision.measurement import Measurement
from modules.vision.objects import LITTER, OBSTACLE, ObjectRoutine, ObjectRoutineConfig
from modules.vision.routines import ROUTINE_NAMES, VisionConfig, VisualRoutines
from modules.vision.walkway import WalkwayRoutine, WalkwayRoutineConfig

__all__ = ["LITTER", "OBSTACLE", "ROUTINE_NAMES", "Measurement", "ObjectRoutine",
           "ObjectRoutineConfig", "VisionConfig", "VisualRoutines", "WalkwayRoutine",
           "WalkwayRoutineConfig", "annotate", "backproject", "camera_rotation", "evaluate",
           "evaluate_arrays", "ground_range", "intrinsics_from_fovy", "project", "state_text"]

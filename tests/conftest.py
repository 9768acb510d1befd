import os

# Offscreen rendering on CPU machines: must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

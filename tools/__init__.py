"""The ``walter`` CLI, experiment runners, Rerun sink, figures and benchmarks.

Offscreen rendering on CPU machines needs EGL; it must be chosen before mujoco is first
imported, so importing any ``tools`` module sets it (an explicit MUJOCO_GL wins).
"""
import os

os.environ.setdefault("MUJOCO_GL", "egl")

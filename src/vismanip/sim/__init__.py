"""The simulated lab (with :mod:`vismanip.tasks`, the only packages that import MuJoCo).

Rendering is headless: ``MUJOCO_GL`` defaults to ``egl`` (CPU rendering through Mesa where no
GPU is present) unless the user set it.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"] if os.environ["MUJOCO_GL"] != "glfw" else "")

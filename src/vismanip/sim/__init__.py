"""The simulated lab (with :mod:`vismanip.tasks`, the only packages that import MuJoCo).

Rendering is headless: ``MUJOCO_GL`` defaults to ``egl`` (CPU rendering through Mesa where no
GPU is present) unless the user set it; Mesa's software rasteriser then runs in the rendering
thread (``LP_NUM_THREADS=0`` unless the user set it).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
# Mesa's llvmpipe (EGL without a GPU) rasterises in the rendering thread itself: one lab, one
# core, whose render CPU is the rendering thread's (llvmpipe's default, a rasteriser thread per
# core, made no clear difference to the CPU time on a shared 2-core machine,
# docs/results/issue17_speed_before_after.json, and with one lab per core in a campaign its
# threads would only oversubscribe the cores); set LP_NUM_THREADS to change it
os.environ.setdefault("LP_NUM_THREADS", "0")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"] if os.environ["MUJOCO_GL"] != "glfw" else "")

"""House rules for the perception modules: no MuJoCo anywhere, Open3D only in vision.pointcloud (its _open3d)."""

from __future__ import annotations

import subprocess
import sys

MODULES = [
    "vismanip.camera.calibration",
    "vismanip.commands.calibrate",
    "vismanip.vision",
    "vismanip.vision.aruco",
    "vismanip.vision.cup_detector",
    "vismanip.vision.synthetic",
    "vismanip.vision.pointcloud",
    "vismanip.vision.pointcloud.conversion",
    "vismanip.vision.pointcloud.plane",
    "vismanip.vision.pointcloud.features",
    "vismanip.vision.pointcloud.registration",
    "vismanip.vision.pointcloud.cup_model",
    "vismanip.vision.pointcloud.cup_pose",
]


def test_perception_imports_without_mujoco_or_open3d():
    code = (
        "import sys\n"
        "sys.modules['mujoco'] = None\n"
        "sys.modules['open3d'] = None\n"
        "sys.modules['ultralytics'] = None\n"
        + "".join(f"import {m}\n" for m in MODULES)
        + "import numpy as np\n"
        "from vismanip.vision.pointcloud import depth_to_points, segment_plane\n"
        "from vismanip.camera.pinhole import PinholeCamera\n"
        "p = depth_to_points(np.ones((4, 5)), PinholeCamera(5, 4, 5.0, 5.0, 2.0, 1.5))\n"
        "assert segment_plane(p, 0.01).success\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_only_pointcloud_imports_open3d():
    from pathlib import Path

    import vismanip

    root = Path(vismanip.__file__).parent
    offenders = [
        str(p.relative_to(root))
        for p in root.rglob("*.py")
        if "open3d" in p.read_text() and p.relative_to(root).as_posix() != "vision/pointcloud/_open3d.py"
        and any(line.lstrip().startswith(("import open3d", "from open3d")) for line in p.read_text().splitlines())
    ]
    assert offenders == []

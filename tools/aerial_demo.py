"""The aerial lab in a few frames: hover about 1 m from the bar, fly closer, move the arm.

Writes PNG frames of the onboard, hand and outside ("observer") cameras to ``--out`` and prints
the vehicle's position error, tilt and the rotor thrusts at each frame.

    MUJOCO_GL=egl python tools/aerial_demo.py --out /tmp/aerial_demo
"""

from __future__ import annotations

import argparse
import pathlib

import cv2
import numpy as np

from vismanip.sim.aerial import Q_ARM_DOWN, AerialWorld


def _save(world: AerialWorld, out: pathlib.Path, tag: str) -> None:
    for cam in ("onboard", "hand", "observer"):
        rgb, _ = world.render(cam)
        cv2.imwrite(str(out / f"{tag}_{cam}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    T = world.T_world_vehicle()
    tilt = np.degrees(np.arccos(np.clip(T[2, 2], -1, 1)))
    print(f"{tag}: t={world.t_s:.2f} s vehicle {np.round(T[:3, 3], 3)} tilt {tilt:.1f} deg "
          f"thrusts {np.round(world.rotor_thrusts(), 2)} N q {np.round(world.arm_state().q, 2)} "
          f"contacts {world.vehicle_contacts()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="aerial_demo", help="output folder")
    args = ap.parse_args()
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    world = AerialWorld()
    world.place((-1.0, 0.0, 1.45), yaw=0.0, q_arm=Q_ARM_DOWN)
    world.run(1.0)
    _save(world, out, "0_hover")
    world.set_references((0.3, 0.0, -0.05), 0.0)  # approach the bar
    world.run(2.0)
    world.set_references(np.zeros(3), 0.0)
    world.run(1.0)
    _save(world, out, "1_near")
    world.set_references(np.zeros(3), 0.0, q_arm=(0.3, 0.4, 0.3, -1.2), gripper=0.3)  # move the arm
    world.run(1.5)
    _save(world, out, "2_arm")
    world.close()


if __name__ == "__main__":
    main()

"""Where the hand camera's render goes on a software rasteriser (issue 17).

    python tools/render_breakdown.py --repeats 40 --json docs/results/issue17_speed_render.json

renders the ``standard`` scenario's hand camera (640x480) in the ready posture and prints the
CPU time (this thread, ms, median of ``--repeats``) of: the whole ``Renderer.render`` with and
without frustum culling; then ``mjr_render`` + ``mjr_readPixels`` of the culled scene cut to its
first N geoms (N = 0: clearing and reading the buffer; the planes come first: floor, then the
backdrop walls), and ``mjr_readPixels`` alone. Run it with ``LP_NUM_THREADS`` unset (the lab's
default 0: the rasterising is this thread's) for CPU times that include the rasteriser.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def _median_ms(f, repeats: int) -> float:
    f()
    out = []
    for _ in range(repeats):
        t0 = time.thread_time()
        f()
        out.append(time.thread_time() - t0)
    return 1e3 * float(np.median(out))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--repeats", type=int, default=40)
    p.add_argument("--json", required=True)
    a = p.parse_args()
    import mujoco

    from vismanip.bench.campaign import build_world
    from vismanip.bench.scenario import load_scenario

    sc = load_scenario("standard")
    world = build_world(sc)
    world.reset(np.asarray(sc.robot.q_start))
    r, d = world.renderer, world.data
    rows = {}
    for cull in (True, False):
        r.cull = cull
        rows[f"Renderer.render, culling {'on' if cull else 'off'}"] = _median_ms(lambda: r.render(d, "hand", 640, 480), a.repeats)
        rows[f"scene geoms, culling {'on' if cull else 'off'}"] = int(r._scene.ngeom)
    r.cull = True
    r.render(d, "hand", 640, 480)
    scene = r._scene
    n_all = scene.ngeom
    rect = mujoco.MjrRect(0, 0, 640, 480)
    buf = np.empty((480, 640, 3), np.uint8)
    names = []
    for i in range(n_all):
        g = scene.geoms[i]
        names.append(mujoco.mj_id2name(world.model, mujoco.mjtObj.mjOBJ_GEOM, g.objid) if g.objtype == mujoco.mjtObj.mjOBJ_GEOM else f"object type {g.objtype}")

    def draw():
        mujoco.mjr_render(rect, scene, r._con)
        mujoco.mjr_readPixels(buf, None, rect, r._con)

    cut = {}
    for n in sorted({0, 1, 2, 3, n_all}):
        scene.ngeom = n
        cut[f"first {n} geoms ({', '.join(names[:n]) if n <= 3 else 'all'})"] = _median_ms(draw, a.repeats)
    scene.ngeom = n_all
    draw()
    rows["mjr_readPixels alone (640x480 RGB)"] = _median_ms(lambda: mujoco.mjr_readPixels(buf, None, rect, r._con), a.repeats)
    world.close()
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parents[1], capture_output=True, text=True).stdout.strip()
    out = {"command": "python " + " ".join(sys.argv), "commit": commit, "seed": None, "repeats": a.repeats,
           "lp_num_threads": os.environ.get("LP_NUM_THREADS"), "load_average": list(os.getloadavg()),
           "cpu_ms_median": rows, "mjr_render_and_read_of_the_culled_scene_cut_ms": cut}
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(out, indent=1))
    for k, v in {**rows, **cut}.items():
        print(f"{k:70s} {v:8.2f}" if isinstance(v, float) else f"{k:70s} {v:8d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Quadric error of ``grasp-quadric`` against the truth, from a campaign JSON (issue 12, papers/001
Sec. III-B). The truth never reaches the skill: this bench-side analysis compares each fit of
the skill's report (``fits``: centre, semi-axes, R per view count) with the *reference
ellipsoid* of the target's mesh (:func:`vismanip.bench.quadric_study.mesh_reference`: the fit to
48 exact silhouettes), the mesh placed where the trial stood it (the placement's x, y, yaw on
the table; settling moves it by a few mm, which this does not see).

Usage: python tools/grasp_quadric_errors.py CAMPAIGN.json [--json OUT]
"""

from __future__ import annotations

import argparse
import functools
import json
from collections import defaultdict

import numpy as np

from vismanip.bench.quadric_study import (
    MeshObject,
    QuadricStudyConfig,
    ellipsoid_errors,
    mesh_reference,
)
from vismanip.estimation.quadric import Ellipsoid
from vismanip.sim.objects import ycb_object
from vismanip.spatial import rotz


@functools.lru_cache(maxsize=16)
def reference_in_object_frame(name: str) -> Ellipsoid:
    """The reference ellipsoid of object ``name`` in its own frame (mesh as the lab uses it)."""
    obj = ycb_object(name)
    ref, _ = mesh_reference(MeshObject(name, obj.vertices.copy(), obj.faces), QuadricStudyConfig())
    return ref


def reference_in_world(name: str, x: float, y: float, yaw: float, table_z: float = 0.75) -> Ellipsoid:
    ref = reference_in_object_frame(name)
    R = rotz(yaw)
    t = np.array([x, y, table_z - float(ycb_object(name).vertices[:, 2].min())])
    return Ellipsoid(R @ ref.centre + t, ref.semi_axes, R @ ref.R_world_quadric)


def trial_errors(trial: dict) -> list[dict]:
    """Errors of every fit of one trial against its target's reference ellipsoid."""
    task, rep = trial["task"], trial["skill_report"]
    k = task["objects"].index(task["target"])
    x, y, yaw = task["poses_xy_yaw"][k]
    ref = reference_in_world(task["target"], x, y, yaw)
    rows = []
    for f in rep.get("fits", []):
        if not f["success"]:
            continue
        est = Ellipsoid(f["centre"], f["semi_axes"], f["R"])
        rows.append({"target": task["target"], "n_views": f["n_views"], **ellipsoid_errors(est, ref), "fit_time_s": f["fit_time_s"]})
    return rows


def summarise(campaign: dict) -> dict:
    rows = [r for t in campaign["per_trial"] for r in trial_errors(t)]
    by_n, by_obj = defaultdict(list), defaultdict(list)
    finals = {}
    for t in campaign["per_trial"]:
        e = trial_errors(t)
        if e:
            finals[t["index"]] = e[-1]
    for r in rows:
        by_n[r["n_views"]].append(r)
    for r in finals.values():
        by_obj[r["target"]].append(r)

    def med(rs, key):
        return float(np.median([r[key] for r in rs]))

    keys = ("axis_error_max", "axis_error_mean", "centre_error_mm", "fit_time_s")
    return {
        "by_views": {n: {"count": len(rs), **{k: med(rs, k) for k in keys}} for n, rs in sorted(by_n.items())},
        "final_by_object": {o: {"count": len(rs), **{k: med(rs, k) for k in keys}} for o, rs in sorted(by_obj.items())},
        "final_all": {"count": len(finals), **{k: med(list(finals.values()), k) for k in keys},
                      "share_axis_le_10pct": float(np.mean([r["axis_error_max"] <= 0.10 for r in finals.values()])),
                      "share_centre_le_5mm": float(np.mean([r["centre_error_mm"] <= 5.0 for r in finals.values()]))},
        "fit_time_s_max": float(max(r["fit_time_s"] for r in rows)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign")
    ap.add_argument("--json")
    a = ap.parse_args()
    with open(a.campaign) as fh:
        out = summarise(json.load(fh))
    text = json.dumps(out, indent=1)
    print(text)
    if a.json:
        with open(a.json, "w") as fh:
            fh.write(text)


if __name__ == "__main__":
    main()

"""``vismanip bench SEQUENCE --skill track-fem|track-cpd|track-rigid``: a campaign of a
deformable-object tracker on one of the lab's soft-body sequences (issue 14;
:mod:`vismanip.bench.tracking_campaign`).

Example::

    vismanip bench dough-lift --skill track-fem --trials 3 --seed 2 --json lift-fem.json

The trackers do not command the arm (the fingers are scripted), so the trials run here one after
another (``--workers`` and ``--executor`` do not apply); without ``--skill`` a sequence runs
``track-fem``. ``--set mesh=s`` picks the tracker's mesh
size (``vismanip track-deformable --mesh``). With ``--json OUT`` each finished trial is kept in
``OUT.trials.jsonl`` (``--resume`` continues a stopped campaign) and ``OUT`` is written atomically
with the command, commit and date.
"""

from __future__ import annotations

import argparse

from rich.table import Table

from ..bench.tracking_campaign import TRACK_SKILLS
from .track_deformable import MESH_SIZES, SEQUENCES

__all__ = ["is_tracking_campaign", "run_tracking", "tracking_table"]


def is_tracking_campaign(args: argparse.Namespace) -> bool:
    """Whether ``vismanip bench`` was asked for a tracking campaign (a deformable sequence or a
    ``track-*`` skill)."""
    return args.scenario in SEQUENCES or (args.skill or "") in TRACK_SKILLS


def _mm(x) -> str:
    return "-" if x is None else f"{x * 1e3:.2f} mm"


def tracking_table(d: dict) -> Table:
    """The campaign's table for people: the issue's medians and the large-deformation ones."""
    t = Table(title=f"{d['sequence']}, {d['skill']}: {d['trials']} trials, seed {d['seed']} (mesh {d['mesh']})")
    t.caption = ("errors: true surface node to tracked surface, median over nodes per frame, then over frames and trials; "
                 "large: nodes > 10 mm from the rest shape's best rigid fit; 95th pct: of the nodes' errors per frame; ms: CPU time of the thread a frame")
    for name in ("trials tracked", "frames", "visible", "occluded", "large, visible", "large, hidden", "95th pct",
                 "ms a frame", "deformed up to"):
        t.add_column(name, justify="right")
    t.add_row(f"{d['successes']}/{d['trials']}", str(d["frames"]), _mm(d["median_visible_error_m"]),
              _mm(d["median_occluded_error_m"]), _mm(d["median_large_visible_error_m"]),
              _mm(d["median_large_occluded_error_m"]), _mm(d["median_p95_error_m"]), f"{d['tracker_ms_per_frame']:.1f}",
              _mm(d["max_nonrigid_displacement_m"]))
    return t


def run_tracking(args: argparse.Namespace) -> int:
    """Run the tracking campaign ``args`` asks for (module doc); exit status 0 when every trial
    tracked every frame, 1 otherwise."""
    from ..bench.journal import trials_file_for
    from ..bench.tracking_campaign import run_tracking_campaign
    from ._common import console, parse_options, provenance, write_json

    if args.skill is None:  # a sequence's default skill: the FEM tracker
        args.skill = "track-fem"
    if args.scenario not in SEQUENCES:
        raise ValueError(f"SCENARIO: a {args.skill} campaign runs on a deformable sequence ({', '.join(SEQUENCES)}), "
                         f"got {args.scenario!r}")
    if args.skill not in TRACK_SKILLS:
        raise ValueError(f"--skill: expected one of {list(TRACK_SKILLS)} on the sequence {args.scenario!r}, got {args.skill!r}")
    for option, given in (("--executor", args.executor != "local"), ("--link", args.link != "none"),
                          ("--object", bool(args.object)), ("--calibration", bool(args.calibration))):
        if given:
            raise ValueError(f"{option}: not with a tracking campaign (its trials run here, one after another)")
    options = parse_options(args.set)
    unknown = sorted(set(options) - {"mesh"})
    if unknown:
        raise ValueError(f"--set: a tracking campaign takes only mesh (one of {list(MESH_SIZES)}), got {unknown}")
    mesh = str(options.get("mesh", "m"))
    trials_file = trials_file_for(args.json) if args.json else None
    if args.resume and trials_file is None:
        raise ValueError("--resume: give the --json PATH of the campaign to continue (its trials are kept in PATH's .trials.jsonl)")

    def progress(trial: dict) -> None:
        if not args.quiet:
            console.print(f"trial {trial['index'] + 1}/{args.trials} (sequence seed {trial['sequence_seed']}): "
                          f"visible {_mm(trial['median_visible_error_m'])}, occluded {_mm(trial['median_occluded_error_m'])}, "
                          f"{trial['tracker_ms_per_frame']:.1f} ms a frame")

    try:
        result = run_tracking_campaign(args.scenario, args.skill, args.trials, args.seed, mesh=mesh, trials_file=trials_file,
                                       resume=args.resume, on_trial=progress)
    except KeyboardInterrupt:
        console.print("interrupted; " + (f"the finished trials are kept in {trials_file}: continue with --resume"
                                         if trials_file else "nothing was kept (give --json PATH to keep the finished trials)"))
        return 130
    d = result.as_dict()
    console.print(tracking_table(d))
    if args.json:
        path = write_json(args.json, {**provenance(), **d})
        trials_file.unlink(missing_ok=True)
        console.print(f"results written to {path}")
    return 0 if d["successes"] == d["trials"] else 1

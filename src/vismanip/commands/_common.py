"""Shared pieces of the campaign commands: progress bars, tables, JSON output."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from ..bench.campaign import CampaignResult, run_campaign
from ..bench.scenario import Scenario
from ..runtime import ReportKey
from ..sim.calibration import CALIBRATION_MODES

__all__ = [
    "campaign_with_progress", "summary_table", "write_json", "report_outputs", "args_for_json", "to_jsonable", "console",
    "parse_options",
    "git_commit", "provenance", "check_count", "check_campaign_args", "make_output_folder",
]

console = Console(stderr=False)


def to_jsonable(obj: Any) -> Any:
    """numpy scalars and arrays, tuples and NaN made JSON-friendly."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def report_outputs(out, video, plots) -> None:
    """Print where a one-episode command wrote its video (None: none), plots and results."""
    if video is not None:
        console.print(f"video: {video}")
    for p in plots:
        console.print(f"plot: {p}")
    console.print(f"results written to {out}")


def write_json(path: str | Path, data: Any) -> Path:
    """Write ``data`` (made JSON-friendly by :func:`to_jsonable`) to ``path``, creating its folder.

    Atomically: the text goes to a temporary file in the same folder, which then replaces
    ``path`` (``os.replace``): a reader, or a run killed half-way, never sees half a file."""
    import os
    import tempfile

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(to_jsonable(data), indent=2)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _umask() -> int:
    import os

    mask = os.umask(0)
    os.umask(mask)
    return mask


def git_commit(short: bool = True) -> str:
    """The commit hash (``short``: abbreviated) of the source tree this package runs from
    ("unknown" outside git)."""
    import subprocess

    try:
        return subprocess.run(["git", "rev-parse", *(["--short"] if short else []), "HEAD"], capture_output=True,
                              text=True, check=True,
                              cwd=Path(__file__).parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def provenance() -> dict[str, str]:
    """Where a results file came from: the command line, the commit, the date (UTC) and the version."""
    import datetime
    import shlex
    import sys

    from .. import __version__

    return {"command": "vismanip " + shlex.join(sys.argv[1:]), "commit": git_commit(),
            "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"), "vismanip_version": __version__}


def args_for_json(args: Any) -> dict[str, Any]:
    """A command's parsed arguments as a dict for its JSON output, without the function that
    ``vismanip`` stores in them (``_run``)."""
    return {k: v for k, v in vars(args).items() if k != "_run"}


def parse_options(items: list[str] | None) -> dict[str, Any]:
    """``KEY=VALUE`` strings to a dict; values parsed as JSON where they can be (numbers,
    true/false, lists), else kept as strings."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise ValueError(f"--set: expected KEY=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        try:
            out[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            out[k.strip()] = v
    return out


def check_count(option: str, value: int, minimum: int = 1) -> None:
    """A ValueError naming ``option`` unless ``value`` is an integer >= ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{option}: expected an integer >= {minimum}, got {value!r}")


def check_campaign_args(scenario: Scenario, skill: str, trials: int, seed: int, workers: int,
                        skill_options: dict[str, Any] | None = None) -> None:
    """Everything a campaign would refuse, checked before a command creates a folder or draws a
    progress bar: the counts (``--trials``, ``--seed``, ``--workers``), the skill's name, that it
    fits the scenario's task kind, and its options (``--set``); a ValueError names the option."""
    from ..skills import check_skill_fits, make_skill

    check_count("--trials", trials)
    check_count("--seed", seed, 0)
    check_count("--workers", workers)
    try:
        check_skill_fits(skill, scenario.task)
    except ValueError as exc:
        raise ValueError(f"--skill: {exc}") from None
    try:
        make_skill(skill, **(skill_options or {}))
    except (ValueError, TypeError) as exc:
        raise ValueError(f"--set: {exc}" if skill_options else f"--skill: {exc}") from None


def make_output_folder(path: str | Path, option: str = "--out") -> Path:
    """Create the output folder ``path`` (and its parents); a ValueError naming ``option`` when
    it cannot be made (a file in the way, no permission, a read-only file system)."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"{option}: cannot create the folder {str(path)!r}: {exc.strerror or exc}") from None
    return path


def campaign_with_progress(scenario: Scenario, skill: str, trials: int, seed: int, workers: int, quiet: bool = False,
                           skill_options: dict[str, Any] | None = None, link=None, **campaign: Any) -> CampaignResult:
    """Run a campaign with a rich progress bar (on the terminal); ``link`` and ``campaign``
    (``executor``, ``scheduler``, ``trials_file``, ``resume``): see :func:`run_campaign`.
    The arguments are checked (:func:`check_campaign_args`) before the bar is drawn."""
    check_campaign_args(scenario, skill, trials, seed, workers, skill_options)
    if quiet:
        return run_campaign(scenario, skill, trials=trials, seed=seed, workers=workers, skill_options=skill_options, link=link,
                            **campaign)
    with Progress(
        TextColumn(f"[bold]{scenario.name}[/] / {skill}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    ) as progress:
        task = progress.add_task("trials", total=trials)
        return run_campaign(
            scenario, skill, trials=trials, seed=seed, workers=workers,
            progress=lambda done, total: progress.update(task, completed=done), skill_options=skill_options, link=link,
            **campaign,
        )


def _fmt(x: float | None, unit: str = "", scale: float = 1.0, digits: int = 3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x * scale:.{digits}g}{unit}"


def summary_table(result: CampaignResult, title: str | None = None) -> Table:
    """A human-readable summary of a campaign."""
    d = result.as_dict()
    opts = ", ".join(f"{k}={v}" for k, v in result.skill_options.items())
    t = Table(title=title or f"{result.scenario}: {result.skill}" + (f" ({opts})" if opts else ""))
    t.add_column("quantity")
    t.add_column("value", justify="right")
    lo, hi = d["ci95"]
    t.add_row("trials", str(d["trials"]))
    t.add_row("successes", str(d["successes"]))
    t.add_row("success rate", f"{d['success_rate']:.3f}  (95% CI {lo:.3f}-{hi:.3f}, Wilson)")
    t.add_row("outcomes", ", ".join(f"{k}: {v}" for k, v in d["reasons"].items()))
    t.add_row(f"median {d.get('error_label', 'catch error')}", _fmt(d["error_m_median"], " mm", 1000.0))
    t.add_row("clipped commands (all trials)", str(d["clipped_commands_total"]))
    if d.get("safety_watched_trials"):
        viol = ", ".join(f"{k}: {v}" for k, v in d["safety_violations"].items()) or "no violation"
        t.add_row("safety stops (monitor)", f"{d['safety_stops']} of {d['safety_watched_trials']} trials ({viol})")
    tm = d["timing_medians"]
    t.add_row("median wall time per episode", _fmt(tm.get("wall_s"), " s"))
    for k in ("physics_s", "render_s", "skill_s"):  # parts of the wall time, not of the simulated time
        if k in tm:
            t.add_row(f"  wall time: of which {k[:-2]}", _fmt(tm[k], " s"))
    t.add_row("median simulated time", _fmt(tm.get("sim_s"), " s"))
    cpf = [t["skill_report"].get(ReportKey.COMPUTE_PER_FRAME_MS_MEDIAN) for t in d["per_trial"] if t.get("skill_report")]
    cpf = [c for c in cpf if c is not None]
    if cpf:
        t.add_row("skill compute per frame (CPU)", f"median {np.median(cpf):.2f} ms (median of the trials' medians)")
    pred = d.get("prediction")
    if pred:
        t.add_row("detector noise (measured)", f"{_fmt(pred['detector_sigma_px_median'], ' px')} centroid, {_fmt(pred['detector_sigma_radius_px_median'], ' px')} radius")
        for k, v in pred["by_lead"].items():
            t.add_row(f"catch-point error {k} s before arrival",
                      f"median {_fmt(v['error_median_m'], ' mm', 1000.0)} (bound {_fmt(v['bound_median_m'], ' mm', 1000.0)}, ratio {_fmt(v['ratio_error_to_bound'], '', 1.0, 2)}, n={v['trials']})")
    _toss_rows(t, d["per_trial"])
    _link_rows(t, d.get("link"))
    t.add_row("campaign wall time", _fmt(d["wall_s"], " s"))
    t.add_row("seed / workers", f"{d['seed']} / {d['workers']}")
    return t


def _link_rows(t: Table, link: dict[str, Any] | None) -> None:
    """Rows of a campaign run across the link (vismanip.bench.link_trial)."""
    if not link:
        return
    t.add_row("link", f"{link['transport']}, {link['mode']}, {'HMAC-signed' if link['signed'] else 'unsigned'}, "
              f"max age {link['max_age_s'] * 1e3:.0f} ms")
    t.add_row("  control periods / round trip", f"{link['cycles']} / median {_fmt(link['round_trip_ms_median'], ' ms')}")
    t.add_row("  stale commands (held) / missed periods / overruns",
              f"{link['stale_commands']} / {link['missed_periods']} / {link['overruns']}")
    dropped = ", ".join(f"{k}: {v}" for k, v in link["dropped"].items() if k != "stale") or "none"
    t.add_row("  packets dropped / links lost", f"{dropped} / {link['links_lost']}")


def _toss_rows(t: Table, per_trial: list[dict[str, Any]]) -> None:
    """Rows of the tossing task's metrics (vismanip.tasks.toss), when the trials have them."""
    ms = [p.get("metrics") or {} for p in per_trial]
    if not any("cup_true_world" in m for m in ms):
        return

    def stats(key: str, unit: str) -> str:
        v = np.array([m[key] for m in ms if m.get(key) is not None], dtype=float)
        if not v.size:
            return "-"
        return f"median {np.median(v):.2f}, p95 {np.percentile(v, 95):.2f}, max {v.max():.2f} {unit} (n={v.size})"

    entered = [m for m in ms if m.get("entered")]
    t.add_row("ball stayed in (of those that entered)", f"{sum(bool(m.get('stayed_in')) for m in entered)} of {len(entered)}")
    t.add_row("landing along / across the throw", f"median {_fmt(np.median([m['landing_along_m'] for m in ms if m.get('landing_along_m') is not None] or [np.nan]), ' mm', 1000.0)}"
              f" / {_fmt(np.median([m['landing_across_m'] for m in ms if m.get('landing_across_m') is not None] or [np.nan]), ' mm', 1000.0)}")
    t.add_row("cup position error (horizontal)", stats("cup_position_error_mm", "mm"))
    t.add_row("cup position error (vision, 3-D)", stats("vision_position_error_3d_mm", "mm"))
    if any(m.get("pose_position_error_mm") is not None for m in ms):
        t.add_row("cup pose error: position", stats("pose_position_error_mm", "mm"))
        t.add_row("cup pose error: axis", stats("pose_axis_error_deg", "deg"))


def add_object_options(parser) -> None:
    """``--object PATH`` (repeatable) with its optional ``--texture`` and ``--mass`` (grasp scenarios)."""
    parser.add_argument(
        "--object", action="append", default=[], metavar="PATH",
        help="(grasp scenarios) a mesh of your own, OBJ or STL in metres (repeatable): each trial's target is "
        "one of these; convex collision parts are made by CoACD and cached",
    )
    parser.add_argument("--texture", action="append", default=[], metavar="PNG",
                        help="a texture for the i-th --object (an OBJ with texture coordinates); repeat in the same order")
    parser.add_argument("--mass", action="append", default=[], type=float, metavar="KG",
                        help="the mass of the i-th --object, kg (default: its hull volume x 400 kg/m^3)")


def add_calibration_option(parser) -> None:
    """``--calibration exact|procedure``: override the scenario's calibration mode."""
    parser.add_argument(
        "--calibration", choices=CALIBRATION_MODES, default=None,
        help="what skills are told of cameras and drag: exact (the truth) or procedure (what the lab's "
        "calibration procedure measures, once per campaign seed, cached); default: the scenario's",
    )


def with_calibration(scenario, args):
    """``scenario`` with ``--calibration`` applied (unchanged without it)."""
    import dataclasses

    mode = getattr(args, "calibration", None)
    return scenario if mode is None else dataclasses.replace(scenario, calibration=mode)


def scenario_with_objects(scenario, args):
    """``scenario`` with the ``--object`` meshes added to a grasp scenario's library as the targets."""
    paths = list(getattr(args, "object", []) or [])
    if not paths:
        if getattr(args, "texture", None) or getattr(args, "mass", None):
            raise ValueError("--texture/--mass: give them after an --object PATH")
        return scenario
    if scenario.task != "grasp":
        raise ValueError(f"--object: only grasp scenarios (task = 'grasp') take objects; {scenario.name!r} is a {scenario.task!r} scenario")
    if len(args.texture) > len(paths) or len(args.mass) > len(paths):
        raise ValueError(f"--texture/--mass: {len(args.texture)} textures and {len(args.mass)} masses for {len(paths)} objects")
    from ..tasks.grasp import with_objects

    objects = [{"path": str(p), **({"texture": str(args.texture[i])} if i < len(args.texture) else {}),
                **({"mass_kg": float(args.mass[i])} if i < len(args.mass) else {})} for i, p in enumerate(paths)]
    return with_objects(scenario, objects)

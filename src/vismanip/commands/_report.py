"""The commands' recorded episode (video and plots of one trial) and their HTML report
(``--report DIR``, :mod:`vismanip.viz.report`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np
from rich.table import Table

from ..bench.campaign import build_world, run_trial
from ..bench.scenario import Scenario
from ..runtime import ReportKey
from ..sim.camera import intrinsics_of
from ..viz.catch_video import catch_overlay
from ..viz.plots import plot_paths
from ..viz.report import ReportTable, write_html_report
from ..viz.video import side_by_side_video
from ._common import provenance

__all__ = ["record_trial", "table_from_rich", "per_trial_table", "campaign_report"]

# what each file a command writes shows, for the report's captions
CAPTIONS = {
    "episode.mp4": "the recorded trial: the outside view beside the robot camera's view (what the skill saw, when it arrived)",
    "paths.png": "the recorded trial: the ball's and the tool's paths",
    "servo_error.png": "the recorded trial: the tracking law's image error (the ball's distance from the image centre) "
                       "during the tracking phase, until the catch plan takes over",
    "prediction_error.png": "catch-point prediction error against the time before arrival, with the Cramér-Rao bound",
}


def record_trial(scenario: Scenario, skill: str, index: int, seed: int, out: Path,
                 skill_options: dict[str, Any] | None = None) -> tuple[dict, list[str]]:
    """Trial ``index`` of the campaign, recorded into ``out``: ``episode.mp4``, ``paths.png`` (where
    the scenario has a ball) and ``servo_error.png`` (where the skill reports its tracking error).
    Returns its outcome and the names of the files written."""
    world = build_world(scenario, seed)
    try:
        tr, ep = run_trial(scenario, skill, index, seed, world, record=True, skill_options=skill_options)
        rec = ep.recording
        ending = None
        if rec.tool_m and getattr(world, "renderer", None) is not None and hasattr(world.renderer, "render_look_at"):
            # the last state seen from above and beside the tool: is the ball in the cup?
            target = np.asarray(rec.tool_m[-1], float)
            close = world.renderer.render_look_at(world.data, target + np.array([0.35, -0.35, 0.45]), target,
                                                  *world.observer_size)
            ending = (close, f"the end (t = {ep.sim_s:.2f} s), close-up of the tool: {tr.reason}")
    finally:
        world.close()
    cam_name = scenario.cameras[0].name if scenario.cameras else None
    frames = rec.camera_frames.get(cam_name, []) if cam_name else []
    overlay = None
    if cam_name and tr.skill_report.get(ReportKey.DETECTED) is not None and cam_name in ep.camera_paths:
        path_t, path_T = ep.camera_paths[cam_name]
        overlay = catch_overlay(tr.skill_report, intrinsics_of(scenario.cameras[0]), path_t, path_T)
    side_by_side_video(out / "episode.mp4", rec.observer, frames, camera_title=f"{cam_name} camera" if cam_name else "",
                       overlay=overlay, ending=ending)
    written = ["episode.mp4"]
    if rec.tool_m and len(rec.ball_m) == len(rec.tool_m):
        plot_paths(
            out / "paths.png", rec.t_s, np.array(rec.ball_m), np.array(rec.tool_m),
            title=f"trial {tr.index}: {tr.reason}", catch_time_s=tr.skill_report.get(ReportKey.T_CATCH_S),
        )
        written.append("paths.png")
    errs = tr.skill_report.get(ReportKey.SERVO_ERROR_NORM)
    if errs:
        _plot_servo_error(out / "servo_error.png", tr, errs, scenario)
        written.append("servo_error.png")
    return {"index": tr.index, "success": tr.success, "reason": tr.reason}, written


def _plot_servo_error(path: Path, tr, errs, scenario: Scenario) -> None:
    """The tracking law's image error of one trial, in pixels, over the tracking phase only (it ends
    when the first catch plan takes over the arm), each sample marked."""
    import math

    from ..viz.plots import plt, save_figure

    t_s, e = (np.asarray(x, float) for x in zip(*errs))
    cam = scenario.cameras[0]
    # normalised image units -> px (the camera's explicit focal length, else MuJoCo's from fovy)
    f_px = cam.fy if getattr(cam, "fy", 0) > 0 else 0.5 * cam.height / math.tan(math.radians(0.5 * cam.fovy_deg))
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(t_s, f_px * e, "o-", ms=4, label="ball's distance from the image centre")
    until = tr.skill_report.get("tracking_until_s")
    if until is not None:
        ax.axvline(float(until), color="k", ls="--", lw=1, label=f"tracking ends: the catch plan takes over ({until:.2f} s)")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("tracking law's image error |s| (px)")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"trial {tr.index}: the tracking phase (the law keeps the ball in view; samples at the skill's log rate)",
                 fontsize=9)
    save_figure(fig, path)


def table_from_rich(table: Table, title: str | None = None) -> ReportTable:
    """A rich table the command printed, as a report table (the same rows, as plain text)."""
    columns = [str(c.header) for c in table.columns]
    cells = [[str(x) for x in c.cells] for c in table.columns]
    rows = [list(r) for r in zip(*cells)] if cells else []
    return ReportTable(title=title or str(table.title or ""), columns=columns, rows=rows,
                       caption=str(table.caption or ""))


def per_trial_table(data: dict[str, Any]) -> ReportTable:
    """Every trial of a campaign (``CampaignResult.as_dict()``): outcome, reason and numbers."""
    label = data.get("error_label") or "error"
    rows, failed = [], set()
    for i, t in enumerate(data["per_trial"]):
        err = t.get("error_m")
        rows.append([t["index"], bool(t["success"]), t.get("outcome", ""), t["reason"],
                     "-" if err is None else f"{1e3 * err:.1f}", f"{t['wall_s']:.2f}", t.get("clipped_commands", 0)])
        if not t["success"]:
            failed.add(i)
    return ReportTable(title="Every trial", columns=["trial", "success", "outcome", "reason", f"{label} (mm)", "wall time (s)",
                                                     "clipped commands"],
                       rows=rows, failed_rows=frozenset(failed), caption="failed trials are shaded")


def campaign_report(folder: str | Path, title: str, data: dict[str, Any], tables: Sequence[ReportTable],
                    media_folder: Path | None = None, media: Sequence[str] = (), files: Sequence[tuple[Path, str]] = ()) -> Path:
    """``folder/index.html`` of one campaign: its tables, the media ``media`` (file names in
    ``media_folder``: MP4s as videos, PNGs as plots) and links to ``files``."""
    out = Path(folder)  # made by the command before its campaign ran (and by write_html_report)
    videos = [(media_folder / m, CAPTIONS.get(m, m)) for m in media if m.endswith(".mp4")]
    images = [(media_folder / m, CAPTIONS.get(m, m)) for m in media if m.endswith(".png")]
    prov = provenance()
    meta = {"command": prov.get("command", ""), "commit": prov.get("commit", ""), "date": prov.get("date", ""),
            "scenario": data.get("scenario", ""), "skill": data.get("skill", ""), "seed": data.get("seed", "")}
    return write_html_report(out, title, meta={k: v for k, v in meta.items() if v != ""}, tables=tables, images=images,
                             videos=videos, files=files)

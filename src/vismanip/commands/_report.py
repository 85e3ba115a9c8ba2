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
from ..viz.plots import plot_curves, plot_paths
from ..viz.report import ReportTable, write_html_report
from ..viz.video import side_by_side_video
from ._common import make_output_folder, provenance

__all__ = ["record_trial", "table_from_rich", "per_trial_table", "campaign_report"]

# what each file a command writes shows, for the report's captions
CAPTIONS = {
    "episode.mp4": "the recorded trial: the outside view beside the robot camera's view (what the skill saw, when it arrived)",
    "paths.png": "the recorded trial: the ball's and the tool's paths",
    "servo_error.png": "the recorded trial: the image-plane error of the tracking law while it tracks (log scale)",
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
    finally:
        world.close()
    rec = ep.recording
    cam_name = scenario.cameras[0].name if scenario.cameras else None
    frames = rec.camera_frames.get(cam_name, []) if cam_name else []
    side_by_side_video(out / "episode.mp4", rec.observer, frames, camera_title=f"{cam_name} camera" if cam_name else "")
    written = ["episode.mp4"]
    if rec.tool_m and len(rec.ball_m) == len(rec.tool_m):
        plot_paths(
            out / "paths.png", rec.t_s, np.array(rec.ball_m), np.array(rec.tool_m),
            title=f"trial {tr.index}: {tr.reason}", catch_time_s=tr.skill_report.get(ReportKey.T_CATCH_S),
        )
        written.append("paths.png")
    errs = tr.skill_report.get(ReportKey.SERVO_ERROR_NORM)
    if errs:
        t_s, e = zip(*errs)
        plot_curves(out / "servo_error.png", {"|e_s| (tracking law)": (t_s, e)}, "t (s)",
                    "image-plane error (normalised units)", title=f"trial {tr.index}: tracking phase", logy=True)
        written.append("servo_error.png")
    return {"index": tr.index, "success": tr.success, "reason": tr.reason}, written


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
    out = make_output_folder(folder, "--report")
    videos = [(media_folder / m, CAPTIONS.get(m, m)) for m in media if m.endswith(".mp4")]
    images = [(media_folder / m, CAPTIONS.get(m, m)) for m in media if m.endswith(".png")]
    prov = provenance()
    meta = {"command": prov.get("command", ""), "commit": prov.get("commit", ""), "date": prov.get("date", ""),
            "scenario": data.get("scenario", ""), "skill": data.get("skill", ""), "seed": data.get("seed", "")}
    return write_html_report(out, title, meta={k: v for k, v in meta.items() if v != ""}, tables=tables, images=images,
                             videos=videos, files=files)

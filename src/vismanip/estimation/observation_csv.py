"""CSV files of ball observations (for ``vismanip estimate-throw``).

A header row names the columns (any order, case-insensitive, extra columns ignored), then one
row per observation. Either

- rays: ``t_s, cx, cy, cz, dx, dy, dz`` -- capture time (s), camera centre (m) and ray direction
  (any length > 0) in the world frame; optional ``sigma_xy`` (noise of the normalised image
  coordinates, i.e. pixel noise / focal length), or
- points: ``t_s, x, y, z`` -- time (s) and 3-D position (m) from stereo or motion capture;
  optional ``sigma_m`` (noise per coordinate, m).

Empty lines and lines starting with ``#`` are skipped. Every error names the file, the line
(1-based) and, for a bad value, the column.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from .observations import PointObservations, RayObservations

__all__ = ["read_observations_csv", "RAY_COLUMNS", "POINT_COLUMNS"]

RAY_COLUMNS = ("t_s", "cx", "cy", "cz", "dx", "dy", "dz")
POINT_COLUMNS = ("t_s", "x", "y", "z")


def _text_lines(path: Path) -> list[tuple[int, str]]:
    """The numbered lines of ``path`` that are neither empty nor comments; a ValueError naming
    the file when it is missing, a folder, unreadable or not UTF-8 text."""
    if path.is_dir():
        raise ValueError(f"{path}: a folder, not a CSV file")
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    try:
        with path.open("r", encoding="utf-8", newline="") as fh:
            return [(i, line) for i, line in enumerate(fh, start=1) if line.strip() and not line.lstrip().startswith("#")]
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text (UTF-8) CSV file: byte {exc.start} is 0x{exc.object[exc.start]:02x}") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot read it: {exc.strerror or exc}") from None


def read_observations_csv(path: str | Path) -> RayObservations | PointObservations:
    """Read rays or 3-D points from a CSV file (see module doc).

    Raises
    ------
    ValueError
        The message names the file, the line and the column of the first problem: a missing
        file, a folder, a file that is not UTF-8 text, missing or
        ambiguous columns, a row with the wrong number of fields, a value that is not a finite
        number, a zero-length direction, times that do not increase, fewer than 3 rows.
    """
    path = Path(path)
    lines = _text_lines(path)
    if not lines:
        raise ValueError(f"{path}: empty file (expected a header row and observations)")
    header_line, header_text = lines[0]
    header = [h.strip().lower() for h in next(csv.reader([header_text]))]
    index = {name: i for i, name in enumerate(header)}
    has_rays = all(c in index for c in RAY_COLUMNS[1:])
    has_points = all(c in index for c in POINT_COLUMNS[1:])
    if "t_s" not in index or has_rays == has_points:
        why = "both ray and point columns" if has_rays and has_points else f"columns {header}"
        raise ValueError(
            f"{path}:{header_line}: header: expected t_s and either cx,cy,cz,dx,dy,dz (rays) or x,y,z (points), got {why}"
        )
    kind = "rays" if has_rays else "points"
    wanted = list(RAY_COLUMNS if has_rays else POINT_COLUMNS)
    sigma_col = "sigma_xy" if has_rays else "sigma_m"
    if sigma_col in index:
        wanted.append(sigma_col)
    values = []
    line_of_row = []
    for lineno, text in lines[1:]:
        fields = next(csv.reader([text]))
        if len(fields) != len(header):
            raise ValueError(f"{path}:{lineno}: expected {len(header)} fields as in the header, got {len(fields)}")
        row = []
        for name in wanted:
            raw = fields[index[name]].strip()
            try:
                v = float(raw)
            except ValueError:
                raise ValueError(f"{path}:{lineno}: column '{name}': expected a number, got {raw!r}") from None
            if not math.isfinite(v):
                raise ValueError(f"{path}:{lineno}: column '{name}': expected a finite number, got {raw!r}")
            if name.startswith("sigma") and not v > 0:
                raise ValueError(f"{path}:{lineno}: column '{name}': expected a value > 0, got {raw!r}")
            row.append(v)
        if has_rays and row[4] == 0.0 and row[5] == 0.0 and row[6] == 0.0:
            raise ValueError(f"{path}:{lineno}: columns 'dx','dy','dz': expected a non-zero ray direction, got (0, 0, 0)")
        if values and row[0] <= values[-1][0]:
            raise ValueError(
                f"{path}:{lineno}: column 't_s': expected increasing times, got {row[0]!r} after {values[-1][0]!r} (line {line_of_row[-1]})"
            )
        values.append(row)
        line_of_row.append(lineno)
    if len(values) < 3:
        raise ValueError(f"{path}: expected at least 3 observations, got {len(values)}")
    data = np.array(values)
    sigma = data[:, -1] if sigma_col in index else None
    if kind == "rays":
        return RayObservations(t_s=data[:, 0], origins=data[:, 1:4], directions=data[:, 4:7], sigma_xy=sigma)
    return PointObservations(data[:, 0], data[:, 1:4], sigma_m=sigma)

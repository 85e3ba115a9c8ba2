"""Reader for Qualisys motion-capture TSV exports with an unlabelled ball marker.

Format (as in ``src/vismanip/data/real/jugglebot_mocap_ball_throws/SOURCE.md``): header lines
``KEY<TAB>value...`` (``NO_OF_FRAMES``, ``FREQUENCY``, ``MARKER_NAMES``, ...), then a column header
line starting ``Frame<TAB>Time``, then one row per frame: frame number, time (s) and X Y Z per
marker in **millimetres**; ``0 0 0`` means "not tracked". The labelled markers are named in
``MARKER_NAMES``; the ball is an unlabelled marker whose slot may change, so
:func:`read_ball_track` takes, per frame, the first non-zero unlabelled slot.

:func:`split_flights` cuts the track into free-flight segments: runs of tracked frames whose
vertical acceleration, from a local quadratic fit, is close to ``-g`` (the bounce and the
thrower's hand give large accelerations). This is our own segmentation heuristic (SOURCE.md
describes a similar check), not part of the data.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["BallTrack", "read_ball_track", "split_flights"]


@dataclass(frozen=True)
class BallTrack:
    """The ball marker over a recording.

    Attributes
    ----------
    t_s : (N,) frame times, s.
    points : (N, 3) ball positions, m, in the mocap frame (z up); NaN where not tracked.
    frequency_hz : capture rate, Hz.
    """

    t_s: np.ndarray
    points: np.ndarray
    frequency_hz: float

    @property
    def tracked(self) -> np.ndarray:
        """(N,) True where the ball was tracked."""
        return ~np.isnan(self.points[:, 0])


def read_ball_track(path: str | Path) -> BallTrack:
    """Read the ball marker from a Qualisys TSV export (see module doc).

    Raises
    ------
    ValueError
        When the file lacks the ``Frame``/``Time`` column header, has rows of the wrong
        length or non-numeric values; the message names the line.
    """
    path = Path(path)
    labelled: list[str] = []
    frequency = float("nan")
    rows: list[list[float]] = []
    header_seen = False
    with path.open("r", encoding="utf-8") as fh:
        for lineno, line in enumerate(fh, start=1):
            parts = line.rstrip("\r\n").split("\t")
            if not header_seen:
                key = parts[0].strip()
                if key == "FREQUENCY" and len(parts) > 1:
                    frequency = float(parts[1])
                elif key == "MARKER_NAMES":
                    labelled = [p.strip() for p in parts[1:] if p.strip()]
                elif key == "Frame" and len(parts) > 1 and parts[1].strip() == "Time":
                    header_seen = True
                continue
            if not line.strip():
                continue
            vals = [p for p in parts if p.strip() != ""]
            if len(vals) < 2 or (len(vals) - 2) % 3 != 0:
                raise ValueError(f"{path}:{lineno}: expected Frame, Time and 3 values per marker, got {len(vals)} values")
            try:
                rows.append([float(v) for v in vals])
            except ValueError as exc:
                raise ValueError(f"{path}:{lineno}: expected numbers: {exc}") from None
    if not header_seen:
        raise ValueError(f"{path}: no column header line starting 'Frame<TAB>Time' found")
    if not rows:
        raise ValueError(f"{path}: no data rows after the column header")
    width = min(len(r) for r in rows)
    data = np.array([r[:width] for r in rows])
    t = data[:, 1]
    xyz = data[:, 2:].reshape(len(data), -1, 3)
    unl = xyz[:, len(labelled):, :]
    points = np.full((len(data), 3), np.nan)
    nonzero = np.any(unl != 0.0, axis=2)  # (N, slots)
    has = nonzero.any(axis=1)
    first = np.argmax(nonzero, axis=1)
    points[has] = unl[np.where(has)[0], first[has]] / 1000.0  # mm -> m
    return BallTrack(t_s=t, points=points, frequency_hz=frequency)


def split_flights(
    track: BallTrack,
    *,
    gravity_mps2: float = 9.81,
    tolerance_mps2: float = 3.0,
    window: int = 11,
    min_duration_s: float = 0.15,
) -> list[tuple[int, int]]:
    """Free-flight segments ``[start, stop)`` (frame indices) of a ball track.

    A frame is in flight when it and its ``window`` neighbours are tracked and the local
    quadratic fit of z over the window gives ``|a_z + g| < tolerance_mps2``; consecutive
    in-flight frames longer than ``min_duration_s`` form a segment (window centres only, which
    keeps half a window away from the bounce or the hand).
    """
    if window < 5 or window % 2 == 0:
        raise ValueError(f"split_flights: window must be an odd integer >= 5, got {window!r}")
    n = len(track.t_s)
    half = window // 2
    z = track.points[:, 2]
    ok = np.zeros(n, dtype=bool)
    tracked = track.tracked
    for i in range(half, n - half):
        sl = slice(i - half, i + half + 1)
        if not tracked[sl].all():
            continue
        tt = track.t_s[sl] - track.t_s[i]
        a = 2.0 * np.polyfit(tt, z[sl], 2)[0]
        ok[i] = abs(a + gravity_mps2) < tolerance_mps2
    segments: list[tuple[int, int]] = []
    i = 0
    while i < n:
        if not ok[i]:
            i += 1
            continue
        j = i
        while j < n and ok[j]:
            j += 1
        start, stop = i, j
        if track.t_s[stop - 1] - track.t_s[start] >= min_duration_s:
            segments.append((start, stop))
        i = j
    return segments

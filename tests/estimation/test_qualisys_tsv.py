"""Qualisys TSV reader on the Jugglebot slices (src/vismanip/data/real/jugglebot_mocap_ball_throws)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.config import data_dir
from vismanip.estimation.qualisys_tsv import read_ball_track, split_flights

DATA = data_dir("real", "jugglebot_mocap_ball_throws")
SIX = DATA / "6_throws_minimal_tracking_loss_frames_1031-1270.tsv"
THREE = DATA / "3_throws_tracking_lost_on_each_frames_1771-1990.tsv"


def test_reads_the_ball_in_metres_with_tracking_loss():
    six = read_ball_track(SIX)
    assert six.frequency_hz == 300.0 and len(six.t_s) == 240
    assert six.t_s[0] == pytest.approx(3.43333) and six.tracked.all()
    assert 0.0 < six.points[:, 2].min() and six.points[:, 2].max() < 2.5  # m, z up
    three = read_ball_track(THREE)
    assert len(three.t_s) == 220 and int((~three.tracked).sum()) == 52
    assert np.all(np.isnan(three.points[:52])) and three.tracked[52:].all()
    assert np.all(np.abs(np.diff(three.t_s) - 1 / 300) < 1e-4)


def test_split_flights_finds_the_free_flight():
    ((a, b),) = split_flights(read_ball_track(SIX))
    assert (a, b) == (14, 218)
    ((a, b),) = split_flights(read_ball_track(THREE))
    assert a >= 52 + 5 and b - a > 100
    with pytest.raises(ValueError, match="window must be an odd integer >= 5"):
        split_flights(read_ball_track(SIX), window=4)


def test_bad_files(tmp_path):
    p = tmp_path / "x.tsv"
    p.write_text("NO_OF_FRAMES\t2\nFREQUENCY\t300\n1\t0.0\t1\t2\t3\n")
    with pytest.raises(ValueError, match="no column header line starting 'Frame<TAB>Time'"):
        read_ball_track(p)
    p.write_text("MARKER_NAMES\ta\nFrame\tTime\ta X\ta Y\ta Z\n1\t0.0\t1\t2\n")
    with pytest.raises(ValueError, match=r"x.tsv:3: expected Frame, Time and 3 values per marker, got 4"):
        read_ball_track(p)
    p.write_text("MARKER_NAMES\ta\nFrame\tTime\ta X\ta Y\ta Z\n1\t0.0\t1\t2\tabc\n")
    with pytest.raises(ValueError, match=r"x.tsv:3: expected numbers"):
        read_ball_track(p)

"""CSV reader of the estimate-throw command: both kinds, and errors naming line and column."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.estimation.observation_csv import read_observations_csv
from vismanip.estimation.observations import PointObservations, RayObservations


def _write(tmp_path, text, name="obs.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_reads_rays_and_points(tmp_path):
    rays = read_observations_csv(_write(tmp_path, "# comment\nT_S, cx,cy,cz,dx,dy,dz,frame\n0,0,0,0,1,0,0,7\n\n0.1,0,0,0,0,2,0,8\n0.2,0,0,1,0,0,3,9\n"))
    assert isinstance(rays, RayObservations) and len(rays) == 3 and rays.sigma_xy is None
    np.testing.assert_allclose(rays.directions, np.eye(3))
    pts = read_observations_csv(_write(tmp_path, "x,y,z,t_s,sigma_m\n1,2,3,0,0.001\n1,2,3,0.1,0.001\n1,2,3,0.2,0.002\n"))
    assert isinstance(pts, PointObservations)
    np.testing.assert_allclose(pts.t_s, [0, 0.1, 0.2])
    np.testing.assert_allclose(pts.sigma_m, [0.001, 0.001, 0.002])


@pytest.mark.parametrize(
    "text, match",
    [
        ("", r"empty file"),
        ("t_s,a,b\n0,1,2\n", r"obs.csv:1: header: expected t_s and either cx,cy,cz,dx,dy,dz \(rays\) or x,y,z"),
        ("x,y,z\n0,1,2\n", r"obs.csv:1: header: expected t_s"),
        ("t_s,x,y,z,cx,cy,cz,dx,dy,dz\n", r"both ray and point columns"),
        ("t_s,x,y,z\n0,1,2,3\n0.1,1,2\n", r"obs.csv:3: expected 4 fields as in the header, got 3"),
        ("t_s,x,y,z\n0,1,2,3\n0.1,1,abc,3\n", r"obs.csv:3: column 'y': expected a number, got 'abc'"),
        ("t_s,x,y,z\n0,1,2,3\n0.1,1,2,nan\n", r"obs.csv:3: column 'z': expected a finite number, got 'nan'"),
        ("t_s,x,y,z\n0,1,2,3\n0,1,2,3\n", r"obs.csv:3: column 't_s': expected increasing times, got 0.0 after 0.0 \(line 2\)"),
        ("t_s,cx,cy,cz,dx,dy,dz\n0,0,0,0,1,0,0\n0.1,0,0,0,0,0,0\n", r"obs.csv:3: columns 'dx','dy','dz': expected a non-zero ray direction"),
        ("t_s,x,y,z,sigma_m\n0,1,2,3,0\n", r"obs.csv:2: column 'sigma_m': expected a value > 0"),
        ("t_s,x,y,z\n0,1,2,3\n0.1,1,2,3\n", r"expected at least 3 observations, got 2"),
    ],
)
def test_errors_name_line_and_column(tmp_path, text, match):
    with pytest.raises(ValueError, match=match):
        read_observations_csv(_write(tmp_path, text))


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        read_observations_csv(tmp_path / "nope.csv")


def test_a_folder_or_a_binary_file_is_named(tmp_path):
    """Issue 18: a folder said "no such file", a binary file a bare UnicodeDecodeError."""
    with pytest.raises(ValueError, match=r"^.+: a folder, not a CSV file$"):
        read_observations_csv(tmp_path)
    binary = tmp_path / "image.csv"
    binary.write_bytes(b"t_s,x,y,z\n\xff\xd8\xff")
    with pytest.raises(ValueError, match=r"image.csv: not a text \(UTF-8\) CSV file: byte 10 is 0xff$"):
        read_observations_csv(binary)

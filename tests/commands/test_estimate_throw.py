"""``vismanip estimate-throw``: run() on synthetic rays, a real mocap throw, and bad files."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from vismanip.commands import estimate_throw
from vismanip.config import data_dir
from vismanip.estimation.qualisys_tsv import read_ball_track, split_flights
from vismanip.estimation.synthetic_throw import (
    MonocularThrowConfig,
    simulate_monocular_throw,
)

DATA = data_dir("real", "jugglebot_mocap_ball_throws")


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    estimate_throw.register(parser)
    return parser.parse_args(list(argv))


def test_rays_csv_both_models(tmp_path, capsys):
    th = simulate_monocular_throw(MonocularThrowConfig(side_speed_mps=0.5))
    obs = th.rays(None)
    rows = np.column_stack([obs.t_s, obs.origins, obs.directions])
    csv = tmp_path / "rays.csv"
    np.savetxt(csv, rows, delimiter=",", header="t_s,cx,cy,cz,dx,dy,dz", comments="", fmt="%.17g")
    out = tmp_path / "fit.json"
    rc = estimate_throw.run(_args(str(csv), "--json", str(out), "--predict-at", "0.9, 0.5"))
    assert rc == 0
    text = capsys.readouterr().out
    assert "drag_free" in text and "residual RMS" in text and "p(0.9 s)" in text
    data = json.loads(out.read_text())
    assert data["kind"] == "rays" and data["n_obs"] == len(obs)
    drag = data["drag"]
    assert drag["success"] and drag["drag_k"] == 0.02 and not drag["drag_k_fitted"]
    np.testing.assert_allclose(drag["p0"], th.p0, atol=1e-6)  # the default k is the true one
    np.testing.assert_allclose(drag["v0"], th.v0, atol=1e-6)
    assert drag["residual_rms_unit"] == "rad" and drag["residual_rms"] < 1e-8
    assert [p["t_s"] for p in drag["predicted"]] == [0.9, 0.5]
    np.testing.assert_allclose(drag["predicted"][0]["p"], th.p_arrival, atol=1e-6)
    # the parabola cannot follow the drag path: larger residuals
    assert data["drag_free"]["residual_rms"] > 100 * drag["residual_rms"]


def test_real_mocap_points_with_fitted_drag(tmp_path):
    track = read_ball_track(DATA / "6_throws_minimal_tracking_loss_frames_1031-1270.tsv")
    ((a, b),) = split_flights(track)
    csv = tmp_path / "mocap.csv"
    rows = np.column_stack([track.t_s[a:b], track.points[a:b]])
    np.savetxt(csv, rows, delimiter=",", header="t_s,x,y,z", comments="", fmt="%.6f")
    out = tmp_path / "fit.json"
    rc = estimate_throw.run(_args(str(csv), "--fit-drag", "--gravity", "9.81", "--json", str(out),
                                  "--predict-at", f"{track.t_s[b - 1]:.5f}"))
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["kind"] == "points" and data["drag"]["drag_k_fitted"]
    assert data["drag"]["residual_rms_unit"] == "m"
    assert data["drag"]["residual_rms"] < 3e-3 and data["drag_free"]["residual_rms"] < 3e-3
    end = np.array(data["drag"]["predicted"][0]["p"])
    assert np.linalg.norm(end - track.points[b - 1]) < 0.01  # fitted through the whole flight (5 mm)


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--predict-at", "0.1,x"], r"--predict-at: expected comma-separated times in s, got 'x'"),
        (["--gravity", "-1"], r"--gravity: expected a value > 0"),
        (["--drag-k", "-0.1"], r"--drag-k: expected a value >= 0"),
        (["--gravity-vector", "0,0"], r"--gravity-vector: expected three comma-separated numbers GX,GY,GZ"),
    ],
)
def test_bad_arguments(tmp_path, argv, match):
    csv = tmp_path / "p.csv"
    csv.write_text("t_s,x,y,z\n0,0,0,1\n0.1,0.1,0,1.2\n0.2,0.2,0,1.3\n")
    with pytest.raises(ValueError, match=match):  # vismanip prints it as "vismanip estimate-throw: error: ..."
        estimate_throw.run(_args(str(csv), *argv))


def test_bad_file_names_line_and_column(tmp_path):
    csv = tmp_path / "bad.csv"
    csv.write_text("t_s,x,y,z\n0,0,0,1\n0.1,0.1,oops,1.2\n")
    with pytest.raises(ValueError, match=r"bad.csv:3: column 'y': expected a number, got 'oops'"):
        estimate_throw.run(_args(str(csv)))


def test_a_binary_file_or_a_folder_is_named(tmp_path, capsys):
    """Issue 18, rough edge 8: a binary file said "'utf-8' codec can't decode byte 0xff" with no
    file name, a folder "no such file"; both now name the file, in vismanip's error format."""
    from vismanip.cli import main

    binary = tmp_path / "throw.csv"
    binary.write_bytes(b"\xff\xd8\xff\xe0 not a csv")
    assert main(["estimate-throw", str(binary)]) == 2
    assert capsys.readouterr().err.strip() == f"vismanip estimate-throw: error: {binary}: not a text (UTF-8) CSV file: byte 0 is 0xff"
    assert main(["estimate-throw", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == f"vismanip estimate-throw: error: {tmp_path}: a folder, not a CSV file"
    assert main(["estimate-throw", str(tmp_path / "nope.csv")]) == 2
    assert capsys.readouterr().err.strip() == f"vismanip estimate-throw: error: {tmp_path / 'nope.csv'}: no such file"


def test_real_mocap_drag_is_not_negative_and_gravity_direction_is_fitted(tmp_path, capsys):
    """Issue 18, rough edge 9: on this real throw the drag fit with gravity along -z gave
    k = -0.019 1/m as "ok". Now k stops at its bound 0 with a note that the data do not
    determine it; with --fit-gravity-direction the fitted g is 9.645 m/s^2, 0.48 deg from -z,
    and k = 0.031 +- 0.001 1/m, determined (residual RMS 2.08 mm -> 0.54 mm)."""
    track = read_ball_track(DATA / "6_throws_minimal_tracking_loss_frames_1031-1270.tsv")
    ((a, b),) = split_flights(track)
    csv = tmp_path / "mocap.csv"
    np.savetxt(csv, np.column_stack([track.t_s[a:b], track.points[a:b]]), delimiter=",", header="t_s,x,y,z", comments="", fmt="%.6f")
    out = tmp_path / "fit.json"
    assert estimate_throw.run(_args(str(csv), "--fit-drag", "--json", str(out))) == 0
    drag = json.loads(out.read_text())["drag"]
    assert drag["drag_k"] == 0.0 and drag["drag_k_at_bound"] and drag["drag_k_determined"] is False
    assert "stopped at its bound 0" in drag["drag_k_note"]
    err = " ".join(capsys.readouterr().err.split())
    assert "note: drag: k stopped at its bound 0" in err and "try --fit-gravity-direction" in err
    assert estimate_throw.run(_args(str(csv), "--fit-drag", "--fit-gravity-direction", "--json", str(out))) == 0
    text = capsys.readouterr().out
    assert "angle of g from -z" in text and "|g|" in text
    data = json.loads(out.read_text())
    drag = data["drag"]
    assert drag["gravity_fitted"] and data["gravity_fitted"]
    assert 0.025 < drag["drag_k"] < 0.04 and drag["drag_k_determined"] and not drag["drag_k_at_bound"]
    assert drag["drag_k_std"] < 0.1 * drag["drag_k"]
    assert 9.55 < drag["gravity_norm_mps2"] < 9.75 and 0.2 < drag["gravity_angle_from_down_deg"] < 0.8
    np.testing.assert_allclose(np.linalg.norm(drag["gravity"]), drag["gravity_norm_mps2"])
    assert drag["residual_rms"] < 1e-3 and data["drag_free"]["residual_rms"] < 1.5e-3
    # the fitted vector, given back as --gravity-vector (a calibration throw), fits the same throw again
    g = ",".join(f"{v:.6f}" for v in drag["gravity"])
    assert estimate_throw.run(_args(str(csv), "--fit-drag", f"--gravity-vector={g}", "--json", str(out))) == 0
    again = json.loads(out.read_text())["drag"]
    assert abs(again["drag_k"] - drag["drag_k"]) < 1e-3 and not again["gravity_fitted"]


def test_failed_fit_exit_status(tmp_path, capsys):
    # three rays at one instant from one point: no trajectory can be recovered
    csv = tmp_path / "deg.csv"
    csv.write_text("t_s,cx,cy,cz,dx,dy,dz\n0,0,0,0,1,0,0\n0.001,0,0,0,1,0,0\n0.002,0,0,0,1,0,0\n")
    assert estimate_throw.run(_args(str(csv))) == 1
    assert "failed" in capsys.readouterr().err

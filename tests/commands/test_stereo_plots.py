"""``vismanip stereo-plots``: runs Case 1 and Case 2 on one throw and writes the paper's plots."""

from __future__ import annotations

import argparse
import json

import pytest

from vismanip.commands import stereo_plots


def _args(tmp_path, **kw):
    p = argparse.ArgumentParser()
    stereo_plots.register(p)
    argv = ["--out", str(tmp_path / "plots"), "--json", str(tmp_path / "s.json")]
    for k, v in kw.items():
        argv += [f"--{k}", str(v)]
    return p.parse_args(argv)


def test_rejects_a_scenario_of_another_kind(tmp_path):
    with pytest.raises(ValueError):
        stereo_plots.run(_args(tmp_path, scenario="standard"))
    with pytest.raises(ValueError):
        stereo_plots.run(_args(tmp_path, trial=-1))


@pytest.mark.sim
@pytest.mark.slow
def test_writes_the_plots_and_the_summary(tmp_path):
    assert stereo_plots.run(_args(tmp_path, trial=0)) == 0
    names = {"u_right.png", "jacobian_error.png", "curves_left.png", "curves_right.png"}
    assert names <= {f.name for f in (tmp_path / "plots").iterdir()}
    s = json.loads((tmp_path / "s.json").read_text())
    assert set(s["episodes"]) == {"catch-stereo", "catch-stereo-true-jacobian"}
    err = s["episodes"]["catch-stereo"]["jacobian_error_after_excitation"]
    assert 0.0 < err < 0.3
    assert s["episodes"]["catch-stereo-true-jacobian"]["jacobian_error_after_excitation"] is None
    series = s["jacobian_error_series"]
    assert len(series["t_s"]) == len(series["relative_error"]) > 40

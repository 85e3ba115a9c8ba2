"""``vismanip ball-detector-bench`` (run() called directly)."""

from __future__ import annotations

import argparse
import json


import pytest

from vismanip.commands import ball_detector_bench as cmd


def _args(*argv):
    p = argparse.ArgumentParser()
    cmd.register(p)
    return p.parse_args(list(argv))


def test_bad_arguments_raise_a_value_error_naming_the_option():
    """vismanip prints them as "vismanip ball-detector-bench: error: ..." with exit status 2."""
    with pytest.raises(ValueError, match=r"^--distances: expected comma-separated distances in m, got 'x'"):
        cmd.run(_args("--distances", "x"))
    with pytest.raises(ValueError, match=r"^--distances: expected distances in \[0.3, 10\] m"):
        cmd.run(_args("--distances", "20"))
    with pytest.raises(ValueError, match=r"expected --positions >= 1"):
        cmd.run(_args("--positions", "0"))


@pytest.mark.sim
def test_small_run_writes_json(tmp_path):
    out = tmp_path / "det.json"
    assert cmd.run(_args("--distances", "2", "--positions", "2", "--repeats", "2", "--json", str(out))) == 0
    data = json.loads(out.read_text())["results"]
    acc = data["accuracy"]["2"]
    assert acc["missed"] == 0
    assert acc["centroid_error_px"]["cone-fit"]["max"] <= 0.5
    assert data["shading_bias"]["plain HSV V>=140"] < -0.04 < data["shading_bias"]["cone-fit"]
    assert data["timing_ms"]["full-image search"] > 0

"""``vismanip throw-bound``: run() prints the bound table and writes JSON; bad arguments."""

from __future__ import annotations

import argparse
import json
import re

import pytest

from vismanip.commands import throw_bound


def _args(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    throw_bound.register(parser)
    return parser.parse_args(list(argv))


def test_bound_table_and_json(tmp_path, capsys):
    out = tmp_path / "b.json"
    assert throw_bound.run(_args("--trials", "1", "--timing", "--json", str(out))) == 0
    text = capsys.readouterr().out
    assert "CRB" in text and "nonlinear RMS" in text and "CPU time per update" in text
    res = json.loads(out.read_text())["results"]
    assert set(res) == {"rotate", "translate", "rotate+radius"}
    assert 0.25 < res["rotate"]["crb_m"]["0.3"] < 0.6 and res["translate"]["crb_m"]["0.3"] < 0.06
    assert res["translate"]["timing"]["n_frames"] == 54 and res["translate"]["timing"]["n_successful"] > 40


def test_bad_arguments(capsys):
    with pytest.raises(ValueError, match=re.escape("--sigma-px: expected a value > 0")):
        throw_bound.run(_args("--sigma-px", "0"))
    with pytest.raises(ValueError):
        throw_bound.run(_args("--trials", "-1"))

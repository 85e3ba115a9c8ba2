"""Campaigns are deterministic: the same seed gives the same numbers whatever the workers."""

import pytest

from vismanip.bench.campaign import run_campaign
from vismanip.bench.metrics import wilson_interval

pytestmark = [pytest.mark.sim, pytest.mark.slow]


def test_same_seed_same_numbers_with_one_or_two_workers():
    a = run_campaign("standard", "oracle", trials=3, seed=7, workers=1)
    b = run_campaign("standard", "oracle", trials=3, seed=7, workers=2)
    ka = [(t.success, t.reason, t.error_m, t.clipped_commands, t.throw["launch_velocity_mps"]) for t in a.per_trial]
    kb = [(t.success, t.reason, t.error_m, t.clipped_commands, t.throw["launch_velocity_mps"]) for t in b.per_trial]
    assert ka == kb
    c = run_campaign("standard", "oracle", trials=3, seed=8, workers=1)
    assert [t.throw for t in c.per_trial] != [t.throw for t in a.per_trial]
    d = a.as_dict()
    for key in ("scenario", "skill", "trials", "seed", "successes", "success_rate", "ci95", "wall_s", "per_trial", "timing_medians"):
        assert key in d
    assert set(d["per_trial"][0]) >= {"index", "seed", "success", "reason", "outcome", "error_m", "clipped_commands"}


def test_wilson_interval():
    lo, hi = wilson_interval(97, 100)
    assert lo == pytest.approx(0.9155, abs=1e-3) and hi == pytest.approx(0.9897, abs=1e-3)
    assert wilson_interval(0, 10)[0] == 0.0
    with pytest.raises(ValueError, match="successes must be in"):
        wilson_interval(11, 10)

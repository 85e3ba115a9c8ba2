"""The catching skills and hold take their options the same way (skills.options.apply_options)."""

import pytest

from vismanip.planning.catch import CatchPlannerConfig
from vismanip.skills import make_skill
from vismanip.skills.oracle import OracleConfig


@pytest.mark.parametrize(
    "name, listed",
    [("catch-mono", "baseline_m"), ("catch-stereo", "lambda_"), ("catch-stereo-true-jacobian", "lambda_"),
     ("oracle", "horizon_s, planner, replan_every_s"), ("hold", r"\(none\)")],
)
def test_unknown_option_is_named_with_the_options(name, listed):
    with pytest.raises(ValueError, match=rf"^{name}: unknown option 'foo'; options: .*{listed}"):
        make_skill(name, foo=1)


def test_oracle_options():
    sk = make_skill("oracle", horizon_s=1.2)  # --set horizon_s=1.2
    assert sk.config == OracleConfig(horizon_s=1.2)
    planner = CatchPlannerConfig(follow_ratio=0.2)
    assert make_skill("oracle", planner=planner).config.planner is planner
    with pytest.raises(ValueError, match=r"OracleConfig.horizon_s: expected a value > 0"):
        make_skill("oracle", horizon_s=0.0)

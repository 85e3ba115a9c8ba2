"""Property tests (hypothesis): any scenario file or observation CSV, however wrong, is loaded or refused
with an error that names where it went wrong (the field, or the file); never another exception."""

import dataclasses

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vismanip.bench.scenario import Scenario, load_scenario
from vismanip.config import from_dict
from vismanip.errors import ConfigError

_scalars = st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12)
_values = st.recursive(_scalars, lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=10), c, max_size=4),
                       max_leaves=12)

_BASE = dataclasses.asdict(load_scenario("standard"))
_TABLES = [k for k, v in _BASE.items() if isinstance(v, dict) and k != "task_options"]


def _load(data) -> None:
    try:
        sc = from_dict(Scenario, data)
    except ConfigError as exc:
        assert str(exc)  # says what was wrong
    else:
        assert isinstance(sc, Scenario)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(_TABLES), st.data())
def test_a_wrong_value_in_any_table_is_a_config_error(table, data):
    fields = sorted(_BASE[table])
    key = data.draw(st.sampled_from(fields + ["no_such_field"]))
    value = data.draw(_values)
    raw = {"name": "prop", table: {key: value}}
    _load(raw)


@settings(max_examples=200, deadline=None)
@given(st.dictionaries(st.sampled_from(["name", "description", "default_skill", "task", "calibration", "cameras",
                                        "task_options", "robot", "physics", "unknown"]), _values, max_size=5))
def test_a_wrong_top_level_is_a_config_error(raw):
    _load(raw)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.dictionaries(st.sampled_from(["name", "mount", "kind", "width", "rate_hz", "fovy_deg", "latency_s",
                                                 "exposure_s", "position_m", "look_at_m", "drop_probability"]),
                                _values, max_size=5), min_size=1, max_size=3))
def test_wrong_cameras_are_config_errors(cameras):
    _load({"name": "prop", "cameras": cameras})


def test_the_error_names_the_field():
    with pytest.raises(ConfigError, match=r"cameras\[hand\]\.rate_hz"):
        from_dict(Scenario, {"name": "x", "cameras": [{"name": "hand", "rate_hz": -1.0}]})


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=300) | st.text(max_size=300).map(str.encode))
def test_any_observation_file_is_read_or_refused_by_name(tmp_path, content):
    from vismanip.estimation.observation_csv import read_observations_csv

    path = tmp_path / "obs.csv"
    path.write_bytes(content)
    try:
        read_observations_csv(path)
    except ValueError as exc:
        assert "obs.csv" in str(exc), str(exc)  # the error names the file


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(["t_s,x,y,z", "t_s,cx,cy,cz,dx,dy,dz"]),
       st.lists(st.lists(st.sampled_from(["0", "1.5", "-2", "nan", "inf", "", "x", "1e400", "0.1"]), min_size=0, max_size=8),
                max_size=6))
def test_a_csv_with_bad_rows_is_refused_by_name(tmp_path, header, rows):
    from vismanip.estimation.observation_csv import read_observations_csv

    path = tmp_path / "throw.csv"
    path.write_text("\n".join([header] + [",".join(r) for r in rows]) + "\n")
    try:
        read_observations_csv(path)
    except ValueError as exc:
        assert "throw.csv" in str(exc), str(exc)

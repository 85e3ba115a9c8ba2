"""Config loading: frozen dataclasses built from TOML tables, validated with errors that name
the field, the expected and the received value.

Every config concept is a frozen dataclass whose ``__post_init__`` checks its own ranges with
the ``check_*`` helpers below. :func:`from_dict` builds a (nested) dataclass from the plain
dict that ``tomllib`` returns, converting lists to tuples, ints to floats where a float is
declared, and rejecting unknown keys.
"""

from __future__ import annotations

import dataclasses
import tomllib
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

from .errors import ConfigError

__all__ = [
    "cache_dir",
    "check_choice",
    "check_interval",
    "check_nonnegative",
    "check_positive",
    "check_range",
    "check_vector",
    "compiled_kernels",
    "data_dir",
    "from_dict",
    "load_toml",
]

T = TypeVar("T")


def cache_dir(kind: str) -> Path:
    """Where vismanip caches computed data of one ``kind`` (convex parts, calibrations): under
    ``$VISMANIP_CACHE``, else ``~/.cache/vismanip``."""
    import os

    root = os.environ.get("VISMANIP_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "vismanip")
    return Path(root) / kind


def compiled_kernels(module: str, enabled: bool = True):
    """The compiled (Numba) kernel module ``module``, e.g. ``"vismanip.vision._ball_kernels"``;
    None when ``enabled`` is False or the module cannot be imported (a stripped install without
    Numba): the caller then runs its numpy reference code."""
    if not enabled:
        return None
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:  # pragma: no cover - Numba is a dependency; kept for a stripped install
        return None


def data_dir(*parts: str) -> Path:
    """A folder of the data shipped inside the package (``vismanip/data/...``): ``data_dir("ycb")``,
    ``data_dir("real", "opencv_features")`` (the real datasets, each with its SOURCE.md)."""
    from importlib import resources

    return Path(str(resources.files("vismanip") / "data")).joinpath(*parts)


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file into a dict; a syntax error names the file and the position."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from exc


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _convert(value: Any, tp: Any, where: str) -> Any:
    """Convert a TOML value to the declared type ``tp`` or raise a ConfigError."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(f"{where}: expected {' or '.join(_type_name(a) for a in args)}, got {value!r}")
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a table ({_type_name(tp)}), got {value!r}")
        return from_dict(tp, value, where)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ConfigError(f"{where}: expected a list of {len(args)} values, got {len(value)}: {value!r}")
        return tuple(_convert(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: expected one of {list(args)}, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    return value


def from_dict(cls: type[T], data: dict[str, Any], where: str = "") -> T:
    """Build the frozen dataclass ``cls`` from ``data``.

    Parameters
    ----------
    cls : a dataclass type; nested dataclass fields are built recursively.
    data : mapping of field name to value, as read from TOML.
    where : dotted path of ``data`` in the whole document, used in error messages.

    Raises
    ------
    ConfigError
        On an unknown key, a missing required key, a value of the wrong type, or a value the
        dataclass's own validation rejects.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Throw:
    ...     speed_mps: float
    ...     target_m: tuple[float, float, float] = (0.0, 0.0, 1.0)
    >>> from_dict(Throw, {"speed_mps": 5, "target_m": [0.5, 0.0, 1.2]})
    Throw(speed_mps=5.0, target_m=(0.5, 0.0, 1.2))
    >>> from_dict(Throw, {"speed": 5}, "scenario.throw")
    Traceback (most recent call last):
        ...
    vismanip.errors.ConfigError: scenario.throw.speed: unknown key in scenario.throw (expected one of: speed_mps, target_m)
    >>> from_dict(Throw, {"speed_mps": "fast"}, "throw")
    Traceback (most recent call last):
        ...
    vismanip.errors.ConfigError: throw.speed_mps: expected a number, got 'fast'
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a table, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    prefix = f"{where}." if where else ""
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(
            f"{prefix}{unknown[0]}: unknown key in {where or cls.__name__} "
            f"(expected one of: {', '.join(sorted(fields))})"
        )
    kwargs = {}
    for name, f in fields.items():
        if name in data:
            kwargs[name] = _convert(data[name], hints[name], f"{prefix}{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(f"{prefix}{name}: required key is missing")
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        if where and not str(exc).startswith(where):
            raise ConfigError(f"{prefix}{exc}") from None
        raise


def check_positive(name: str, value: float) -> None:
    """Raise ConfigError unless ``value > 0``.

    >>> check_positive("camera.rate_hz", 30.0)
    >>> check_positive("camera.rate_hz", 0)
    Traceback (most recent call last):
        ...
    vismanip.errors.ConfigError: camera.rate_hz: expected a value > 0, got 0
    """
    if not value > 0:
        raise ConfigError(f"{name}: expected a value > 0, got {value!r}")


def check_nonnegative(name: str, value: float) -> None:
    """Raise ConfigError unless ``value >= 0``."""
    if not value >= 0:
        raise ConfigError(f"{name}: expected a value >= 0, got {value!r}")


def check_range(name: str, value: float, lo: float, hi: float) -> None:
    """Raise ConfigError unless ``lo <= value <= hi``.

    >>> check_range("gripper", 1.5, 0.0, 1.0)
    Traceback (most recent call last):
        ...
    vismanip.errors.ConfigError: gripper: expected a value in [0.0, 1.0], got 1.5
    """
    if not lo <= value <= hi:
        raise ConfigError(f"{name}: expected a value in [{lo}, {hi}], got {value!r}")


def check_choice(name: str, value: Any, choices: typing.Iterable[Any]) -> None:
    """Raise ConfigError unless ``value`` is one of ``choices``.

    >>> check_choice("robot.tool", "spoon", ["cup", "paddle", "gripper"])
    Traceback (most recent call last):
        ...
    vismanip.errors.ConfigError: robot.tool: expected one of ['cup', 'paddle', 'gripper'], got 'spoon'
    """
    choices = list(choices)
    if value not in choices:
        raise ConfigError(f"{name}: expected one of {choices}, got {value!r}")


def check_vector(name: str, value: typing.Sequence[float], length: int) -> None:
    """Raise ConfigError unless ``value`` is a sequence of ``length`` finite numbers.

    >>> check_vector("camera.position_m", (1.0, 0.0, 2.0), 3)
    >>> check_vector("camera.position_m", (1.0, float("nan"), 2.0), 3)
    Traceback (most recent call last):
        ...
    vismanip.errors.ConfigError: camera.position_m: expected 3 finite numbers, got (1.0, nan, 2.0)
    """
    try:
        ok = len(value) == length and all(float(v) == float(v) and abs(float(v)) != float("inf") for v in value)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError(f"{name}: expected {length} finite numbers, got {value!r}")


def check_interval(name: str, value: typing.Sequence[float], lo: float = -float("inf"), hi: float = float("inf")) -> None:
    """Raise ConfigError unless ``value`` is ``(a, b)`` with ``lo <= a <= b <= hi``.

    >>> check_interval("depth_range_m", (0.8, 4.0), lo=0.0)
    >>> check_interval("depth_range_m", (4.0, 0.8), lo=0.0)
    Traceback (most recent call last):
        ...
    vismanip.errors.ConfigError: depth_range_m: expected [min, max] with 0.0 <= min <= max <= inf, got [4.0, 0.8]
    """
    check_vector(name, value, 2)
    a, b = value
    if not (lo <= a <= b <= hi):
        raise ConfigError(f"{name}: expected [min, max] with {lo} <= min <= max <= {hi}, got {list(value)!r}")

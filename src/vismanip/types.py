"""Array aliases used in signatures, and the one checker of vector arguments.

Shapes, frames and units are in each docstring."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

__all__ = ["FloatArray", "Vec3", "Mat3", "Mat4", "Image", "DepthImage", "as_vector"]

FloatArray = npt.NDArray[np.float64]
Vec3 = npt.NDArray[np.float64]  # (3,)
Mat3 = npt.NDArray[np.float64]  # (3, 3)
Mat4 = npt.NDArray[np.float64]  # (4, 4) homogeneous transform
Image = npt.NDArray[np.uint8]  # (H, W, 3) RGB
DepthImage = npt.NDArray[np.float32]  # (H, W) metres, NaN where invalid


def as_vector(name: str, value, n: int | None = None, *, finite: bool = True) -> FloatArray:
    """``value`` as a float64 vector, or a ValueError that names the argument.

    The one checker of vector arguments of the algorithm layers (``name`` first, then the
    value, then the expected length ``n``; ``None`` accepts any length).

    >>> as_vector("p_o", [1, 2, 3], 3)
    array([1., 2., 3.])
    >>> as_vector("p_o", [1, 2], 3)
    Traceback (most recent call last):
    ...
    ValueError: p_o: expected shape (3,), got (2,)
    >>> as_vector("e_s", [0.0, float("nan")])
    Traceback (most recent call last):
    ...
    ValueError: e_s: expected finite values, got [0.0, nan]
    """
    a = np.asarray(value, dtype=float)
    if a.ndim != 1 or (n is not None and a.shape != (n,)):
        want = f"({n},)" if n is not None else "(d,)"
        raise ValueError(f"{name}: expected shape {want}, got {np.shape(value)}")
    if finite and not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: expected finite values, got {a.tolist()}")
    return a

"""Gaussian pixel noise of the simulated cameras, drawn in the 8-bit image's own integer domain.

A camera's image is ``rgb = clip(floor(m + sigma z + 1/2), 0, 255)`` per pixel and channel, with
``m`` the rendered value (the mean of the exposure's ``n`` sub-frame renders, so a multiple of
``1/n``), ``z`` standard normal, independent per pixel, channel and frame: Gaussian read noise
quantised by an 8-bit converter. Drawing ``z`` as a float and rounding costs ~17 ns a value with
NumPy's ziggurat on the lab's machines (16 ms for one 640x480 frame), while the image only ever
sees ``k = floor(f + sigma z + 1/2)``, the integer offset (``f = r / n`` the mean's fractional
part). So the offset is drawn directly from its exact distribution

    P(k | f) = Phi((k + 1/2 - f) / sigma) - Phi((k - 1/2 - f) / sigma),

by Marsaglia's table method (G. Marsaglia, "Generating discrete random variables in a computer",
Comm. ACM 6(1), 1963): each pixel takes 16 random bits, ``u``; ``floor(65536 P(k))`` entries of a
65536-entry table hold ``k``, the remaining entries (their total is the sum of the rounded-off
parts, < 30 / 65536) are escapes, and an escaped pixel draws ``k`` from the rounded-off parts'
distribution (:meth:`numpy.random.Generator.choice`, double precision). The offsets then have
the distribution above exactly (to double precision: the tails to |k| = 8 sigma + 2, beyond
which P < 1e-15), so the image has the same distribution as the float pipeline's, Gaussian and
independent per pixel, channel and frame, at ~2 ms a frame. The random stream is not the float
pipeline's: the same seed gives other noise (and other campaign trials) than before issue 17.

The 16-bit uniforms come from the camera's generator (``bit_generator.random_raw``: four per
64-bit output); the table look-up, the clip and the escapes' list are one Numba pass
(:mod:`._pixel_noise_kernels`).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["offset_pmf", "noisy_image", "round_mean"]

_BITS = 16
_SIZE = 1 << _BITS


def offset_pmf(sigma: float, f: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The offsets ``k`` (K,) int and their probabilities (K,) of ``floor(f + sigma z + 1/2)``.

    >>> ks, p = offset_pmf(2.0)
    >>> int(ks[np.argmax(p)]), round(float(p.sum()), 12), round(float(p[ks == 0][0]), 4)
    (0, 1.0, 0.1974)
    """
    if not (math.isfinite(sigma) and 0 < sigma <= 1000):
        raise ValueError(f"sigma: expected a noise level in (0, 1000] grey levels, got {sigma!r}")
    K = int(math.ceil(8.0 * sigma)) + 2
    ks = np.arange(-K, K + 1)
    edges = (np.arange(-K, K + 2) - 0.5 - f) / sigma  # cell k is [k - 1/2 - f, k + 1/2 - f) / sigma
    from scipy.special import ndtr

    cdf = ndtr(edges)
    p = np.diff(cdf)
    p /= p.sum()
    return ks, p


@lru_cache(maxsize=16)
def _tables(sigma: float, n: int) -> tuple[np.ndarray, tuple[tuple[np.ndarray, np.ndarray], ...]]:
    """The look-up table (n, 65536) int16 (the offset, or the escape entry) for each remainder
    ``r`` of the sum of ``n`` renders, and each row's escape distribution (offsets, pmf)."""
    from ._pixel_noise_kernels import ESCAPE

    lut = np.full((n, _SIZE), ESCAPE, np.int16)
    escapes = []
    for r in range(n):
        ks, p = offset_pmf(sigma, r / n)
        counts = np.floor(p * _SIZE).astype(np.int64)
        lut[r, : counts.sum()] = np.repeat(ks, counts)
        rest = p - counts / _SIZE
        escapes.append((ks, rest / rest.sum()))
    lut.setflags(write=False)
    return lut, tuple(escapes)


def round_mean(acc: np.ndarray, n: int) -> np.ndarray:
    """``floor(acc / n + 1/2)`` as uint8 (the noiseless image of ``n`` summed renders)."""
    if n == 1:
        return acc.astype(np.uint8, copy=False)
    return ((2 * acc.astype(np.int32) + n) // (2 * n)).astype(np.uint8)


def noisy_image(acc: np.ndarray, n: int, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """The camera's image: ``clip(floor(acc / n + sigma z + 1/2), 0, 255)`` (module doc).

    Parameters
    ----------
    acc : (H, W, C) uint8 render (``n == 1``) or unsigned integer sum of ``n`` renders.
    n : number of summed renders (>= 1).
    sigma : noise standard deviation, grey levels (> 0).
    rng : the camera's generator (advanced by ``ceil(size / 4)`` 64-bit draws, plus the escapes).

    Returns
    -------
    (H, W, C) uint8.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected the number of summed renders (an integer >= 1), got {n!r}")
    if acc.dtype.kind != "u":
        raise ValueError(f"acc: expected unsigned integer renders, got dtype {acc.dtype}")
    from . import _pixel_noise_kernels as kern

    lut, escapes = _tables(float(sigma), int(n))
    flat = np.ascontiguousarray(acc).reshape(-1)
    size = flat.size
    u16 = rng.bit_generator.random_raw((size + 3) // 4).view(np.uint16)
    out = np.empty(size, np.uint8)
    esc = np.empty(size, np.intp)
    if n == 1:
        if flat.dtype != np.uint8:
            raise ValueError(f"acc: expected a uint8 render for n = 1, got dtype {flat.dtype}")
        m = kern.noisy_single(flat, u16, lut, out, esc)
    else:
        m = kern.noisy_mean(flat, int(n), u16, lut, out, esc)
    if m:
        idx = esc[:m]
        a = flat[idx].astype(np.int64)
        q, r = np.divmod(a, n)
        k = np.empty(m, np.int64)
        for cls in np.unique(r):
            sel = r == cls
            ks, p = escapes[int(cls)]
            k[sel] = ks[rng.choice(len(ks), size=int(np.count_nonzero(sel)), p=p)]
        out[idx] = np.clip(q + k, 0, 255)
    return out.reshape(acc.shape)

"""Gaussian pixel noise of the simulated cameras, drawn in the 8-bit image's own integer domain.

A camera's image is ``rgb = clip(floor(m + sigma z + 1/2), 0, 255)`` per pixel and channel, with
``m`` the rendered value (the mean of the exposure's ``n`` sub-frame renders, so a multiple of
``1/n``), ``z`` standard normal, independent per pixel, channel and frame: Gaussian read noise
quantised by an 8-bit converter. Drawing ``z`` as a float and rounding costs ~17 ns a value with
NumPy's ziggurat on the lab's machines (16 ms for one 640x480 frame), while the image only ever
sees ``k = floor(f + sigma z + 1/2)``, the integer offset (``f = r / n`` the mean's fractional
part). So the offset is drawn directly from its exact distribution

    P(k | f) = Phi((k + 1/2 - f) / sigma) - Phi((k - 1/2 - f) / sigma),

by Marsaglia's table method in two stages (G. Marsaglia, "Generating discrete random variables in
a computer", Comm. ACM 6(1), 1963): each pixel takes 8 random bits, ``u``; ``floor(256 P(k))``
entries of a 256-entry table hold ``k`` and the remaining ones (3 % of the mass for sigma = 2)
are escapes; an escaped pixel takes 16 more bits into a 65,536-entry table of the rounded-off
parts' distribution, whose own remainder (< 30 / 65536 of it) escapes to an exact draw
(:meth:`numpy.random.Generator.choice`, double precision). The offsets then have the
distribution above exactly (to double precision: the tails to |k| = 8 sigma + 2, beyond which
P < 1e-15), so the image has the same distribution as the float pipeline's, Gaussian and
independent per pixel, channel and frame, with 9 random bits a value on average instead of a
float normal's 32 and more (the CPU time of a frame: ``vismanip speed``'s noise stage,
docs/results/issue17_speed_before_after.json). The random stream is not the float pipeline's: the
same seed gives other noise (and other campaign trials) than before issue 17.

The uniforms come from the camera's noise generator (``bit_generator.random_raw``: eight 8-bit
uniforms a 64-bit draw, and for the second stage a buffer of ``N / 16`` 16-bit uniforms a frame
of ``N`` values, twice the expected need; a pixel that finds it used up draws its second stage
exactly too);
the table look-ups, the clip and the escapes' lists are one Numba pass
(:mod:`._pixel_noise_kernels`).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["offset_pmf", "noisy_image", "round_mean"]

_BITS = 16
_SIZE = 1 << _BITS
_SECOND_DIV = 64  # the second stage's buffer: one 64-bit draw (four 16-bit uniforms) per 64 values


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
def _tables(sigma: float, n: int):
    """For each remainder ``r`` of the sum of ``n`` renders: the first-stage table (n, 256), the
    second-stage table (n, 65536) (int16 offsets or the escape entry), and the exact
    distributions (offsets, pmf) of a second-stage escape and of the second stage itself."""
    from ._pixel_noise_kernels import ESCAPE

    t1 = np.full((n, 256), ESCAPE, np.int16)
    t2 = np.full((n, _SIZE), ESCAPE, np.int16)
    escapes, second = [], []
    for r in range(n):
        ks, p = offset_pmf(sigma, r / n)
        c1 = np.floor(p * 256).astype(np.int64)
        t1[r, : c1.sum()] = np.repeat(ks, c1)
        rest = p - c1 / 256  # what the first stage leaves: the second stage's distribution
        q = rest / rest.sum() if rest.sum() > 0 else p
        c2 = np.floor(q * _SIZE).astype(np.int64)
        t2[r, : c2.sum()] = np.repeat(ks, c2)
        rest2 = q - c2 / _SIZE
        # (no escape entries at all if the table took the whole mass: the pmf is then unused)
        escapes.append((ks, rest2 / rest2.sum() if rest2.sum() > 0 else q))
        second.append((ks, q))
    t1.setflags(write=False)
    t2.setflags(write=False)
    return t1, t2, tuple(escapes), tuple(second)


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
    rng : the camera's noise generator (advanced by ``ceil(size / 8) + ceil(size / 64)`` 64-bit
        draws, plus the exact escapes).

    Returns
    -------
    (H, W, C) uint8.
    """
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected the number of summed renders (an integer >= 1), got {n!r}")
    if acc.dtype.kind != "u":
        raise ValueError(f"acc: expected unsigned integer renders, got dtype {acc.dtype}")
    from . import _pixel_noise_kernels as kern

    t1, t2, escapes, second = _tables(float(sigma), int(n))
    flat = np.ascontiguousarray(acc).reshape(-1)
    size = flat.size
    if n == 1 and flat.dtype != np.uint8:
        raise ValueError(f"acc: expected a uint8 render for n = 1, got dtype {flat.dtype}")
    u8 = rng.bit_generator.random_raw((size + 7) // 8).view(np.uint8)
    u16 = rng.bit_generator.random_raw((size + _SECOND_DIV - 1) // _SECOND_DIV).view(np.uint16)
    out = np.empty(size, np.uint8)
    esc_a = np.empty(size, np.intp)
    esc_b = np.empty(size, np.intp)
    ma, mb = kern.noisy_mean(flat, int(n), u8, u16, t1, t2, out, esc_a, esc_b)
    for idx, dists in ((esc_a[:ma], escapes), (esc_b[:mb], second)):
        if len(idx) == 0:
            continue
        q, r = np.divmod(flat[idx].astype(np.int64), n)
        k = np.empty(len(idx), np.int64)
        for cls in np.unique(r):
            sel = r == cls
            ks, p = dists[int(cls)]
            k[sel] = ks[rng.choice(len(ks), size=int(np.count_nonzero(sel)), p=p)]
        out[idx] = np.clip(q + k, 0, 255)
    return out.reshape(acc.shape)

"""Numba kernel of :mod:`vismanip.sim.pixel_noise` (imported on the first noisy frame).

One pass over the pixels: the 16-bit uniform of each pixel picks its offset ``k`` in the table
of its remainder class; the value ``q + k`` is clipped to [0, 255]; pixels whose uniform falls
on an escape entry are listed for the exact second stage (done in numpy by the caller).
"""

from __future__ import annotations

from numba import njit

ESCAPE = -32768  # the table's escape entry (no offset is this large)


@njit(cache=True, nogil=True)
def noisy_single(img, u16, lut, out, esc):  # pragma: no cover - compiled
    """``n == 1``: img (N,) uint8, u16 (>= N,) uint16, lut (1, 65536) int16 -> out (N,) uint8;
    returns the number of escapes written to ``esc`` (pixel indices)."""
    m = 0
    table = lut[0]
    for i in range(img.size):
        k = table[u16[i]]
        v = img[i]
        if k == ESCAPE:
            esc[m] = i
            m += 1
        else:
            v = v + k
        out[i] = 0 if v < 0 else (255 if v > 255 else v)
    return m


@njit(cache=True, nogil=True)
def noisy_mean(acc, n, u16, lut, out, esc):  # pragma: no cover - compiled
    """``n > 1`` sub-frames: acc (N,) integer sums of n renders; the mean's integer part ``q``
    and remainder ``r`` (``acc = q n + r``) pick the table row ``r``. Escapes keep ``q``."""
    m = 0
    inv = 1.0 / n
    for i in range(acc.size):
        a = acc[i]
        q = int((a + 0.5) * inv)  # exact: (a + 1/2) / n is at least 1 / (2 n) from an integer
        r = a - q * n
        k = lut[r, u16[i]]
        v = q
        if k == ESCAPE:
            esc[m] = i
            m += 1
        else:
            v = q + k
        out[i] = 0 if v < 0 else (255 if v > 255 else v)
    return m

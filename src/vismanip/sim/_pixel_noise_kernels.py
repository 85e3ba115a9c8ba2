"""Numba kernel of :mod:`vismanip.sim.pixel_noise` (imported on the first noisy frame).

One pass over the pixels: the pixel's 8-bit uniform picks its offset ``k`` in the first-stage
table of its remainder class (256 entries); on an escape entry the next 16-bit uniform of the
second buffer picks it in the second-stage table (65,536 entries); the value ``q + k`` is
clipped to [0, 255]. Pixels whose second-stage uniform falls on an escape entry are listed in
``esc_a``, and pixels that found the second buffer used up (it holds twice the expected need)
in ``esc_b``: the caller draws both exactly (numpy).
"""

from __future__ import annotations

from numba import njit

ESCAPE = -32768  # the tables' escape entry (no offset is this large)


@njit(cache=True, nogil=True)
def noisy_mean(acc, n, u8, u16, t1, t2, out, esc_a, esc_b):  # pragma: no cover - compiled
    """acc (N,) uint8 render (n == 1) or integer sums of n renders; tables t1 (n, 256), t2
    (n, 65536) int16 -> out (N,) uint8; returns the numbers of escapes (esc_a, esc_b), whose
    pixels hold ``clip(q)`` until the caller adds their offsets."""
    ma = 0
    mb = 0
    j = 0
    n2 = u16.size
    inv = 1.0 / n
    for i in range(acc.size):
        a = acc[i]
        if n == 1:
            q = a
            r = 0
        else:
            q = int((a + 0.5) * inv)  # exact: (a + 1/2) / n is at least 1 / (2 n) from an integer
            r = a - q * n
        k = t1[r, u8[i]]
        if k == ESCAPE:
            if j < n2:
                k = t2[r, u16[j]]
                j += 1
                if k == ESCAPE:
                    esc_a[ma] = i
                    ma += 1
                    k = 0
            else:
                esc_b[mb] = i
                mb += 1
                k = 0
        v = q + k
        out[i] = 0 if v < 0 else (255 if v > 255 else v)
    return ma, mb

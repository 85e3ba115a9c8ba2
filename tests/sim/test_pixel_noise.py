"""The cameras' pixel noise drawn in the integer domain (sim/pixel_noise.py, issue 17): the same
distribution as the float pipeline ``clip(floor(m + sigma z + 1/2), 0, 255)``, Gaussian and
independent per pixel, channel and frame."""

import numpy as np
import pytest

from vismanip.sim import pixel_noise
from vismanip.sim.pixel_noise import noisy_image, offset_pmf, round_mean


def _frames(n_frames, value=100, sigma=2.0, seed=0, shape=(240, 320, 3)):
    rng = np.random.default_rng(seed)
    img = np.full(shape, value, np.uint8)
    return np.stack([noisy_image(img, 1, sigma, rng).astype(np.int64) - value for _ in range(n_frames)])


def test_the_offsets_follow_the_rounded_gaussian_exactly():
    d = _frames(8)  # 1.8 M offsets
    ks, p = offset_pmf(2.0)
    N = d.size
    # mean and standard deviation against the rounded Gaussian's (var sigma^2 + 1/12 to 1e-6)
    var = float(np.sum(p * ks**2))
    assert abs(var - (4.0 + 1.0 / 12.0)) < 1e-4
    assert abs(d.mean()) < 4 * np.sqrt(var / N)
    assert abs(d.var() - var) < 4 * var * np.sqrt(2.0 / N)
    # chi-square against the exact pmf, cells with >= 20 expected counts (tails pooled)
    counts = np.array([np.count_nonzero(d == k) for k in ks])
    expected = p * N
    big = expected >= 20
    obs = np.r_[counts[big], counts[~big].sum()]
    exp = np.r_[expected[big], expected[~big].sum()]
    chi2 = float(np.sum((obs - exp) ** 2 / exp))
    dof = len(obs) - 1
    assert chi2 < dof + 5 * np.sqrt(2 * dof), (chi2, dof)
    # the tails (|k| >= 6: 3 sigma and beyond, where the table's escapes matter) are there
    tail = np.count_nonzero(np.abs(d) >= 6)
    e_tail = float(p[np.abs(ks) >= 6].sum()) * N
    assert abs(tail - e_tail) < 5 * np.sqrt(e_tail)


def _chi2_ok(d, ks, p):
    N = d.size
    counts = np.array([np.count_nonzero(d == k) for k in ks])
    expected = p * N
    big = expected >= 20
    obs = np.r_[counts[big], counts[~big].sum()]
    exp = np.r_[expected[big], expected[~big].sum()]
    chi2 = float(np.sum((obs - exp) ** 2 / exp))
    dof = len(obs) - 1
    return chi2 < dof + 5 * np.sqrt(2 * dof), (chi2, dof)


def test_the_exact_fallbacks_keep_the_distribution(monkeypatch):
    """With the second stage's buffer (nearly) empty every escaped pixel takes the exact
    fallback draws: the distribution is the same."""
    monkeypatch.setattr(pixel_noise, "_SECOND_DIV", 1 << 20)
    d = _frames(4, shape=(200, 300, 3))
    ks, p = offset_pmf(2.0)
    ok, info = _chi2_ok(d, ks, p)
    assert ok, info
    tail = np.count_nonzero(np.abs(d) >= 4)  # 2 sigma: where the first stage escapes
    e_tail = float(p[np.abs(ks) >= 4].sum()) * d.size
    assert abs(tail - e_tail) < 5 * np.sqrt(e_tail)


def test_the_pmf_is_that_of_rounded_float_normals():
    """The float pipeline this replaces: floor(sigma z + 1/2) of NumPy's normals."""
    z = np.random.default_rng(3).standard_normal(2_000_000)
    k = np.floor(2.0 * z + 0.5).astype(int)
    ks, p = offset_pmf(2.0)
    emp = np.array([np.mean(k == v) for v in ks])
    se = np.sqrt(p * (1 - p) / len(z))
    assert np.all(np.abs(emp - p) <= 5 * se + 1e-7)


def test_noise_is_independent_between_neighbours_channels_and_frames():
    d = _frames(4).astype(float)
    lim = lambda n: 5.0 / np.sqrt(n)  # noqa: E731 - |r| of independent samples, 5 standard errors

    def r(a, b):
        a, b = a.ravel(), b.ravel()
        return float(np.corrcoef(a, b)[0, 1]), a.size

    for a, b in [
        (d[:, :, :-1], d[:, :, 1:]),  # horizontal neighbours
        (d[:, :-1], d[:, 1:]),  # vertical neighbours
        (d[..., 0], d[..., 1]),  # channels of a pixel
        (d[:-1], d[1:]),  # the same pixel in consecutive frames
        (d[:, :, :-4], d[:, :, 4:]),  # the 16-bit uniforms come four to a 64-bit draw
    ]:
        rho, n = r(a, b)
        assert abs(rho) < lim(n), rho


def test_clipping_and_the_mean_of_summed_renders():
    rng = np.random.default_rng(1)
    # at black and white the image is the clipped rounded Gaussian
    for v in (0, 255):
        out = noisy_image(np.full((200, 200, 3), v, np.uint8), 1, 2.0, rng).astype(int)
        ks, p = offset_pmf(2.0)
        clipped = np.clip(v + ks, 0, 255)
        assert abs(out.mean() - float(np.sum(p * clipped))) < 0.02
    # 8 sub-frames summing to a mean with a fractional part: mean kept, sigma as asked
    acc = np.full((300, 300, 3), 8 * 100 + 3, np.uint16)
    out = noisy_image(acc, 8, 1.5, rng).astype(float)
    ks, p = offset_pmf(1.5, 3 / 8)
    assert abs(out.mean() - (100 + float(np.sum(p * ks)))) < 0.02
    assert abs(float(np.sum(p * ks)) - 3 / 8) < 1e-6  # the rounded value is unbiased
    assert abs(out.std() - np.sqrt(float(np.sum(p * ks**2)) - float(np.sum(p * ks)) ** 2)) < 0.02
    # without noise: rounding to nearest (halves up), as the float pipeline did
    assert round_mean(np.array([[[8 * 7 + 4]]], np.uint16), 8).item() == 8


def test_the_same_seed_gives_the_same_noise():
    assert np.array_equal(_frames(2, seed=5), _frames(2, seed=5))
    assert not np.array_equal(_frames(1, seed=5), _frames(1, seed=6))


def test_bad_input_is_named():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="sigma"):
        noisy_image(np.zeros((2, 2, 3), np.uint8), 1, -1.0, rng)
    with pytest.raises(ValueError, match="acc: expected unsigned"):
        noisy_image(np.zeros((2, 2, 3), np.float32), 1, 2.0, rng)
    with pytest.raises(ValueError, match="n: expected"):
        noisy_image(np.zeros((2, 2, 3), np.uint8), 0, 2.0, rng)

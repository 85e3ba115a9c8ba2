"""Tests of the quintic trajectories (lecture papers/000 slide 15/54; Siciliano et al. Sec. 4.2.1)."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.planning.polynomial import Quintic, quintic


def _fd(q: Quintic, t: float, h: float = 1e-6):
    p1, v1, _ = q.evaluate(t + h)
    p0, v0, _ = q.evaluate(t - h)
    return (p1 - p0) / (2 * h), (v1 - v0) / (2 * h)


def test_boundary_conditions():
    p0, v0, a0 = np.array([0.1, -0.2, 1.0]), np.array([0.5, 0.0, -0.3]), np.array([1.0, 2.0, 0.0])
    p1, v1, a1 = np.array([0.6, 0.3, 1.4]), np.array([-0.2, 0.1, 0.0]), np.array([0.0, -1.0, 0.5])
    q = quintic(p0, p1, 0.7, v0, v1, a0, a1, t0=2.0)
    for got, want in zip(q.evaluate(2.0), (p0, v0, a0)):
        np.testing.assert_allclose(got, want, atol=1e-12)
    for got, want in zip(q.evaluate(2.7 - 1e-12), (p1, v1, a1)):
        np.testing.assert_allclose(got, want, atol=1e-9)
    # derivatives are consistent inside
    for t in (2.1, 2.35, 2.6):
        dp, dv = _fd(q, t)
        _, v, a = q.evaluate(t)
        np.testing.assert_allclose(dp, v, atol=1e-6)
        np.testing.assert_allclose(dv, a, atol=1e-5)


def test_rest_to_rest_is_the_classic_profile():
    # 10 s^3 - 15 s^4 + 6 s^5 (Siciliano et al. eq. 4.9 ff. with zero end velocities/accelerations)
    q = quintic([0.0], [1.0], 2.0)
    for s in (0.25, 0.5, 0.8):
        assert q.evaluate(2.0 * s)[0][0] == pytest.approx(10 * s**3 - 15 * s**4 + 6 * s**5)
    assert q.evaluate(1.0)[1][0] == pytest.approx(1.875 / 2.0)  # peak speed 15/8 h/T


def test_outside_the_interval():
    q = quintic([0.0, 0.0], [1.0, 2.0], 1.0, v1=[0.5, 0.0])
    p, v, a = q.evaluate(1.5)
    np.testing.assert_allclose(p, [1.25, 2.0])
    np.testing.assert_allclose(v, [0.5, 0.0])
    np.testing.assert_allclose(a, 0.0)
    p, v, a = q.evaluate(-1.0)
    np.testing.assert_allclose(p, 0.0)
    np.testing.assert_allclose(v, 0.0)


def test_replanning_is_continuous_and_reaches_the_new_goal():
    q = quintic([0.0, 0.0, 1.0], [0.5, 0.2, 1.2], 0.6)
    t_sw = 0.25
    q2 = q.replanned(t_sw, [0.45, 0.3, 1.1], T=0.35, v1=[0.1, 0.0, 0.0])
    for a, b in zip(q.evaluate(t_sw), q2.evaluate(t_sw)):
        np.testing.assert_allclose(a, b, atol=1e-12)  # position, velocity, acceleration continuous
    np.testing.assert_allclose(q2.evaluate(0.6 - 1e-12)[0], [0.45, 0.3, 1.1], atol=1e-9)
    np.testing.assert_allclose(q2.evaluate(0.6 - 1e-12)[1], [0.1, 0.0, 0.0], atol=1e-8)
    # repeated re-planning (as the catch-point estimate improves) keeps C^2 continuity
    cur, t = q2, t_sw
    goal = np.array([0.45, 0.3, 1.1])
    rng = np.random.default_rng(1)
    for _ in range(10):
        t += 0.02
        goal = goal + rng.normal(0, 0.01, 3)
        nxt = cur.replanned(t, goal, T=0.6 - t + 0.01)
        for a, b in zip(cur.evaluate(t), nxt.evaluate(t)):
            np.testing.assert_allclose(a, b, atol=1e-10)
        cur = nxt
    np.testing.assert_allclose(cur.evaluate(cur.t_end)[0], goal, atol=1e-9)


def test_bad_inputs():
    with pytest.raises(ValueError, match="expected a duration T > 0 s"):
        quintic([0.0], [1.0], 0.0)
    with pytest.raises(ValueError, match=r"p1: expected shape \(2,\), got \(1,\)"):
        quintic([0.0, 0.0], [1.0], 1.0)
    with pytest.raises(ValueError, match="v0: expected finite values"):
        quintic([0.0], [1.0], 1.0, v0=[np.nan])

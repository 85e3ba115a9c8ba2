"""The Numba kernels of the ball's flight (estimation/_ballistic_kernels.py, issue 17) against the
numpy code they replace: the same numbers."""

import numpy as np
import pytest

from vismanip.estimation import ballistics
from vismanip.estimation.ballistics import BallisticModel
from vismanip.estimation.flight_sensitivity import propagate_with_sensitivity


@pytest.fixture
def numpy_only(monkeypatch):
    def run(f):
        monkeypatch.setattr(ballistics, "USE_KERNELS", False)
        try:
            return f()
        finally:
            monkeypatch.setattr(ballistics, "USE_KERNELS", True)
    return run


@pytest.mark.parametrize("k, step", [(0.02, 0.005), (0.12, 0.01), (0.0, 0.005)])
def test_propagate_kernel_matches_the_numpy_loop(numpy_only, k, step):
    assert ballistics._kernels() is not None
    m = BallisticModel(drag_k=k, max_step_s=step)
    rng = np.random.default_rng(4)
    for _ in range(5):
        p0, v0 = rng.normal(0, 1, 3), rng.normal(0, 4, 3)
        ts = np.r_[rng.uniform(-0.5, 1.5, 40), 0.0, 0.3, 0.3]
        P, V = m.propagate(p0, v0, ts, t0_s=0.1)
        Pn, Vn = numpy_only(lambda: m.propagate(p0, v0, ts, t0_s=0.1))
        np.testing.assert_allclose(P, Pn, rtol=0, atol=1e-12)
        np.testing.assert_allclose(V, Vn, rtol=0, atol=1e-12)
    p, v = m.propagate(p0, v0, 0.7)
    assert p.shape == (3,) and v.shape == (3,)


@pytest.mark.parametrize("need_g", [False, True])
def test_sensitivity_kernel_matches_the_numpy_loop(numpy_only, need_g):
    rng = np.random.default_rng(5)
    g = np.array([0.0, 0.0, -9.81])
    for _ in range(4):
        p0, v0 = rng.normal(0, 1, 3), rng.normal(0, 4, 3)
        ts = rng.uniform(-0.4, 1.2, 30)
        a = propagate_with_sensitivity(p0, v0, 0.05, g, ts, need_g=need_g)
        b = numpy_only(lambda: propagate_with_sensitivity(p0, v0, 0.05, g, ts, need_g=need_g))
        for name in ("p", "v", "dp", "dv"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12)

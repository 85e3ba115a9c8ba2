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


def test_levenberg_marquardt_is_least_squares_lm(monkeypatch):
    """The refinement's direct MINPACK call gives least_squares(method="lm")'s estimates."""
    from scipy.optimize import least_squares

    from vismanip.estimation import ballistic_fit as bf
    from vismanip.estimation.observations import RayObservations

    rng = np.random.default_rng(7)
    m = BallisticModel(drag_k=0.02)
    t = np.linspace(0.0, 0.5, 25)
    P, _ = m.propagate(np.array([3.5, 0.2, 1.3]), np.array([-4.0, -0.2, 3.0]), t)
    c = np.column_stack([np.zeros(len(t)), np.linspace(-0.5, 0.5, len(t)), np.zeros(len(t))])  # a moving camera
    d = P - c + rng.normal(0, 0.002, P.shape)
    obs = RayObservations(t_s=t, origins=c, directions=d)
    cfg = bf.BallisticFitConfig()

    def old(problem, x0, config):
        return least_squares(problem.fun, x0, jac=problem.jac, method="lm", x_scale="jac",
                             ftol=config.ftol, xtol=config.xtol, gtol=config.gtol, max_nfev=config.max_nfev)

    a = bf.fit_rays(obs, m, cfg)
    monkeypatch.setattr(bf, "_levenberg_marquardt", old)
    b = bf.fit_rays(obs, m, cfg)
    assert a.success and b.success and a.nfev == b.nfev and a.converged == b.converged
    np.testing.assert_allclose(a.p0, b.p0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.v0, b.v0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.covariance, b.covariance, rtol=1e-9, atol=0)

"""Co-rotational linear FEM on tetrahedra with implicit Euler + CG (issue 14; lecture 000, the
"Finite Element Method (FEM)" and co-rotational slides; Müller & Gross 2004)."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vismanip.estimation.fem import (
    CorotationalFem,
    FemMaterial,
    ImplicitEulerSettings,
    conjugate_gradient,
    element_stiffness,
    lame_parameters,
    polar_rotations,
)
from vismanip.estimation.tet_mesh import TetMesh, box_tet_mesh, disc_tet_mesh

HAS_NUMBA = importlib.util.find_spec("numba") is not None
UNIT_TET = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def test_element_stiffness_of_the_unit_tetrahedron_by_hand():
    """K_e of the right unit tetrahedron, E = 1, nu = 0.25 (lambda = mu = 0.4), V = 1/6.

    The shape-function gradients are g0 = (-1, -1, -1), g1 = e_x, g2 = e_y, g3 = e_z, and for a
    linear tetrahedron K_ij^ab = V (lambda g_i^a g_j^b + mu g_i^b g_j^a + mu delta_ab g_i . g_j).
    """
    E, nu = 1.0, 0.25
    lam, mu = lame_parameters(E, nu)
    assert lam == pytest.approx(0.4) and mu == pytest.approx(0.4)
    K = element_stiffness(UNIT_TET, E, nu)
    V = 1.0 / 6.0
    # entries worked out by hand: node 0 x-x: V (lambda + mu + 3 mu); node 0 x-y: V (lambda + mu)
    assert K[0, 0] == pytest.approx(V * (lam + 4 * mu))
    assert K[0, 1] == pytest.approx(V * (lam + mu))
    assert K[3, 3] == pytest.approx(V * (lam + 2 * mu))  # node 1 x-x
    assert K[4, 4] == pytest.approx(V * mu)  # node 1 y-y
    assert K[3, 7] == pytest.approx(V * lam)  # node 1 x, node 2 y
    assert K[4, 6] == pytest.approx(V * mu)  # node 1 y, node 2 x
    assert K[3, 6] == pytest.approx(0.0)  # node 1 x, node 2 x
    # the whole matrix against the index formula
    g = np.array([[-1.0, -1, -1], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    K_hand = np.zeros((12, 12))
    for i in range(4):
        for j in range(4):
            for a in range(3):
                for b in range(3):
                    K_hand[3 * i + a, 3 * j + b] = V * (lam * g[i, a] * g[j, b] + mu * g[i, b] * g[j, a]
                                                        + mu * (a == b) * g[i] @ g[j])
    np.testing.assert_allclose(K, K_hand, atol=1e-15)
    # six rigid-body modes: zero eigenvalues, the rest positive
    w = np.linalg.eigvalsh(K)
    assert np.sum(np.abs(w) < 1e-12) == 6 and np.all(w[6:] > 1e-3)


@pytest.mark.parametrize("backend", ["numpy", pytest.param("numba", marks=pytest.mark.skipif(not HAS_NUMBA, reason="numba"))])
def test_a_rigidly_rotated_mesh_has_no_corotational_elastic_force(backend):
    mesh = box_tet_mesh((0.2, 0.05, 0.03), (4, 2, 2))
    fem = CorotationalFem(mesh, FemMaterial(young_modulus_pa=1e5), backend=backend)
    Q = Rotation.from_rotvec([0.4, -2.1, 1.3]).as_matrix()  # a large rotation (about 144 deg)
    x = mesh.nodes @ Q.T + np.array([0.3, -0.2, 0.5])
    np.testing.assert_allclose(fem.rotations(x), np.broadcast_to(Q, (mesh.n_tets, 3, 3)), atol=1e-12)
    assert np.abs(fem.elastic_forces(x)).max() < 1e-9
    assert fem.elastic_energy(x) < 1e-10  # J; rounding of K_e applied to a pure translation
    # the linear (not co-rotated) element force K_e u of the same motion is far from zero
    u = (x - mesh.nodes)[mesh.tets].reshape(mesh.n_tets, 12)
    assert np.abs(np.einsum("mij,mj->mi", fem.K_e, u)).max() > 1.0


def test_polar_rotation_is_proper_for_an_inverted_element():
    F = np.diag([1.2, 0.9, -0.3])[None]  # det < 0: the polar factor would be a reflection
    R = polar_rotations(F)[0]
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R, np.diag([1.0, 1.0, 1.0]), atol=1e-12)  # the nearest rotation


def _dense_step(fem: CorotationalFem, x, v, f_ext, ks, h):
    """The implicit Euler step of Baraff & Witkin 1998 written densely, element by element."""
    n = 3 * fem.n_nodes
    K = np.zeros((n, n))
    f = np.zeros(n)
    for e, tet in enumerate(fem.mesh.tets):
        Xe, xe = fem.X0[tet], x[tet]
        F = np.column_stack([xe[k] - xe[0] for k in (1, 2, 3)]) @ np.linalg.inv(np.column_stack([Xe[k] - Xe[0] for k in (1, 2, 3)]))
        U, _, Vt = np.linalg.svd(F)
        R = U @ Vt
        R12 = np.kron(np.eye(4), R)
        Ke = element_stiffness(Xe, fem.material.young_modulus_pa, fem.material.poisson_ratio)
        dofs = (3 * tet[:, None] + np.arange(3)).ravel()
        K[np.ix_(dofs, dofs)] += R12 @ Ke @ R12.T
        f[dofs] += R12 @ Ke @ (R12.T @ xe.ravel() - Xe.ravel())
    M = np.diag(fem.mass_diag)
    D = fem.material.rayleigh_mass * M + fem.material.rayleigh_stiffness * K
    Ks = np.diag(np.repeat(ks, 3))
    A = M + h * D + h * h * (K + Ks)
    b = h * (f_ext.ravel() - f - D @ v.ravel() - h * (K + Ks) @ v.ravel())
    free = fem.free_dofs
    dv = np.zeros(n)
    dv[free] = np.linalg.solve(A[np.ix_(free, free)], b[free])
    v_new = np.where(free, v.ravel() + dv, 0.0)
    return x + h * v_new.reshape(-1, 3), v_new.reshape(-1, 3)


@pytest.mark.parametrize("backend", ["numpy", pytest.param("numba", marks=pytest.mark.skipif(not HAS_NUMBA, reason="numba"))])
def test_implicit_euler_with_cg_equals_the_dense_solve(backend):
    rng = np.random.default_rng(3)
    mesh = box_tet_mesh((0.1, 0.04, 0.04), (3, 2, 2))
    material = FemMaterial(young_modulus_pa=5e4, poisson_ratio=0.35, rayleigh_mass=0.5, rayleigh_stiffness=0.02)
    fixed = np.flatnonzero(mesh.nodes[:, 0] < 1e-9)
    fem = CorotationalFem(mesh, material, fixed=fixed, backend=backend)
    R0 = Rotation.from_rotvec([0.2, 0.5, -0.3]).as_matrix()
    x = mesh.nodes @ R0.T + rng.normal(scale=3e-3, size=mesh.nodes.shape)
    v = rng.normal(scale=0.05, size=x.shape)
    v[fixed] = 0.0
    f_ext = rng.normal(scale=0.5, size=x.shape)
    ks = rng.uniform(0.0, 50.0, size=mesh.n_nodes)
    h = 0.02
    step = fem.step(x, v, f_ext, ImplicitEulerSettings(dt_s=h, cg_iterations=500, cg_tolerance=1e-13), ext_stiffness=ks)
    x_ref, v_ref = _dense_step(fem, x, v, f_ext, ks, h)
    assert step.cg.converged
    np.testing.assert_allclose(step.v, v_ref, atol=1e-9 * np.abs(v_ref).max())
    np.testing.assert_allclose(step.x, x_ref, atol=1e-12)
    assert np.all(step.v[fixed] == 0.0)
    # with SOFA's cap of 25 iterations (this stiff little system is not converged by then) the
    # step is within a few per cent of the exact one
    capped = fem.step(x, v, f_ext, ImplicitEulerSettings(dt_s=h, cg_iterations=25, cg_tolerance=0.0), ext_stiffness=ks)
    assert capped.cg.iterations == 25 and not capped.cg.converged
    assert np.abs(capped.x - x_ref).max() < 0.05 * np.abs(x_ref - x).max()


def test_conjugate_gradient_solves_a_spd_system_and_projects_fixed_entries():
    rng = np.random.default_rng(0)
    B = rng.normal(size=(8, 8))
    A = B @ B.T + 8 * np.eye(8)
    b = rng.normal(size=8)
    free = np.ones(8, dtype=bool)
    free[[1, 5]] = False
    res = conjugate_gradient(A, b, max_iterations=50, tolerance=1e-14, free=free, diagonal=np.diag(A))
    ref = np.zeros(8)
    ref[free] = np.linalg.solve(A[np.ix_(free, free)], b[free])
    assert res.converged and res.iterations <= 6  # n_free iterations in exact arithmetic (+ rounding)
    np.testing.assert_allclose(res.x, ref, atol=1e-12)
    with pytest.raises(ValueError, match="free: expected shape"):
        conjugate_gradient(A, b, free=np.ones(3, dtype=bool))


def _cantilever(cells, L=0.2, h=0.02, E=1e5, load_n=1e-3):
    mesh = box_tet_mesh((L, h, h), cells)
    fem = CorotationalFem(mesh, FemMaterial(young_modulus_pa=E, poisson_ratio=0.3),
                          fixed=np.flatnonzero(mesh.nodes[:, 0] < 1e-9), backend="numpy")
    tip = np.flatnonzero(mesh.nodes[:, 0] > L - 1e-9)
    f = np.zeros_like(mesh.nodes)
    f[tip, 2] = -load_n / len(tip)
    x = fem.static_solve(f)
    return fem, f, x, -float(np.mean(x[tip, 2] - mesh.nodes[tip, 2]))


def test_cantilever_static_deflection_approaches_the_beam_formula():
    """Tip load F on a clamped square beam: Euler-Bernoulli's delta = F L^3 / (3 E I), I = h^4/12.

    Linear tetrahedra are too stiff in bending (shear locking), so the deflection rises towards
    the beam formula as the mesh is refined; the geometric (Aitken) extrapolation of three
    meshes lands within 10 % of it (the clamp and the 3-D Poisson effect stiffen slightly).
    """
    L, h, E, F = 0.2, 0.02, 1e5, 1e-3
    d_beam = F * L**3 / (3 * E * h**4 / 12)
    d = [_cantilever(c, L, h, E, F)[3] for c in ((20, 2, 2), (30, 3, 3), (40, 4, 4))]
    assert d[0] < d[1] < d[2] < d_beam
    assert d[2] > 0.7 * d_beam
    aitken = d[2] - (d[2] - d[1]) ** 2 / ((d[2] - d[1]) - (d[1] - d[0]))
    assert aitken == pytest.approx(d_beam, rel=0.10)


def test_released_cantilever_loses_energy_under_damping():
    fem, f, x, _ = _cantilever((10, 2, 2), load_n=5e-3)
    material = FemMaterial(young_modulus_pa=1e5, poisson_ratio=0.3, rayleigh_stiffness=0.01, rayleigh_mass=2.0)
    fem = CorotationalFem(fem.mesh, material, fixed=fem.fixed, backend="numpy")
    v = np.zeros_like(x)
    settings = ImplicitEulerSettings(dt_s=0.05, cg_iterations=100, cg_tolerance=1e-10)  # 3 s in all
    energies = []
    for _ in range(60):
        energies.append(fem.elastic_energy(x) + 0.5 * float(fem.node_mass @ np.sum(v * v, axis=1)))
        step = fem.step(x, v, None, settings)
        x, v = step.x, step.v
    energies = np.array(energies)
    assert np.all(np.diff(energies) <= 1e-12 * energies[0])
    assert energies[-1] < 0.05 * energies[0]


@pytest.mark.skipif(not HAS_NUMBA, reason="numba")
def test_numba_and_numpy_backends_agree_on_a_tetgen_disc():
    mesh = disc_tet_mesh(radius_m=0.06, thickness_m=0.015, sections=12)
    rng = np.random.default_rng(1)
    x = mesh.nodes + rng.normal(scale=2e-3, size=mesh.nodes.shape)
    v = rng.normal(scale=0.01, size=x.shape)
    a = CorotationalFem(mesh, backend="numpy")
    b = CorotationalFem(mesh, backend="numba")
    np.testing.assert_allclose(b.rotations(x), a.rotations(x), atol=1e-10)
    np.testing.assert_allclose(b.elastic_forces(x), a.elastic_forces(x), atol=1e-9)
    np.testing.assert_allclose(b.step(x, v).x, a.step(x, v).x, atol=1e-12)


def test_bad_inputs_name_the_field():
    with pytest.raises(ValueError, match="poisson_ratio"):
        FemMaterial(poisson_ratio=0.5)
    with pytest.raises(ValueError, match="cg_iterations"):
        ImplicitEulerSettings(cg_iterations=0)
    mesh = box_tet_mesh((0.1, 0.1, 0.1), (1, 1, 1))
    fem = CorotationalFem(mesh, backend="numpy")
    with pytest.raises(ValueError, match=r"x: expected shape \(8, 3\)"):
        fem.elastic_forces(np.zeros((7, 3)))
    with pytest.raises(ValueError, match="backend"):
        CorotationalFem(mesh, backend="cuda")
    bad = TetMesh(nodes=mesh.nodes, tets=mesh.tets[:, [0, 1, 3, 2]], faces=mesh.faces)
    with pytest.raises(ValueError, match="positively oriented"):
        CorotationalFem(bad, backend="numpy")


def test_meshes_are_closed_and_outward():
    for mesh in (box_tet_mesh((0.1, 0.05, 0.02), (3, 2, 1)), disc_tet_mesh(radius_m=0.05, sections=10)):
        x = mesh.nodes[mesh.faces]
        normal_area = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]) / 2
        # closed surface: the area vectors sum to zero; divergence theorem: volume = sum(c . n A) / 3
        assert np.abs(normal_area.sum(axis=0)).max() < 1e-12
        vol_surface = float(np.sum(np.einsum("ij,ij->i", x.mean(axis=1), normal_area)) / 3)
        e = mesh.nodes[mesh.tets]
        vol_tets = float(np.sum(np.linalg.det(np.stack([e[:, 1] - e[:, 0], e[:, 2] - e[:, 0], e[:, 3] - e[:, 0]], -1))) / 6)
        assert vol_surface == pytest.approx(vol_tets, rel=1e-9) and vol_tets > 0

"""The contact force a deformation implies and Young's modulus from it (issue 14's stretch):
exact on a static FEM equilibrium under a known press."""

from __future__ import annotations

import numpy as np
import pytest

from vismanip.estimation.deformable_force import contact_force, contact_nodes, identify_young_modulus
from vismanip.estimation.fem import CorotationalFem, FemMaterial
from vismanip.estimation.tet_mesh import box_tet_mesh


def _pressed_block(E: float, load_n: float):
    mesh = box_tet_mesh((0.08, 0.06, 0.03), (8, 6, 3))
    bottom = np.flatnonzero(mesh.nodes[:, 2] < 1e-9)
    fem = CorotationalFem(mesh, FemMaterial(young_modulus_pa=E, poisson_ratio=0.3), fixed=bottom, backend="numpy")
    centre = np.array([0.04, 0.03, 0.03 + 0.01])  # a 10 mm fingertip resting on the top face
    touched = contact_nodes(mesh.nodes, centre, 0.01, margin_m=0.003)
    f_ext = np.zeros((mesh.n_nodes, 3))
    f_ext[touched] = [0.1 * load_n, 0.0, -load_n] / np.array([len(touched)] * 3)  # down, and a little sideways
    x = fem.static_solve(f_ext, iterations=20)
    return mesh, fem, touched, x, f_ext[touched].sum(axis=0)


def test_the_force_of_a_static_press_is_recovered_from_the_deformation():
    mesh, fem, touched, x, applied = _pressed_block(E=1e4, load_n=0.5)
    assert len(touched) >= 1 and np.abs(x - mesh.nodes).max() > 1e-3  # millimetres of dent
    np.testing.assert_allclose(contact_force(fem, x, touched), applied, atol=1e-6)
    assert np.allclose(contact_force(fem, x, []), 0.0)


def test_youngs_modulus_is_identified_from_the_measured_force():
    # the deformation of a 1.5e4 Pa block under known presses; the model assumes 2e4 Pa
    shapes, measured = [], []
    for load in (0.2, 0.4, 0.6):
        mesh, fem_true, touched, x, applied = _pressed_block(E=1.5e4, load_n=load)
        shapes.append((x, touched))
        measured.append(applied)
    model = CorotationalFem(mesh, FemMaterial(young_modulus_pa=2e4, poisson_ratio=0.3), backend="numpy")
    f_model = [contact_force(model, x, t) for x, t in shapes]
    E, residual = identify_young_modulus(f_model, measured, 2e4)
    assert E == pytest.approx(1.5e4, rel=1e-4) and residual < 1e-4


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="f_model, f_measured"):
        identify_young_modulus(np.zeros((2, 3)), np.zeros((3, 3)), 1e4)
    with pytest.raises(ValueError, match="every force is zero"):
        identify_young_modulus(np.zeros((2, 3)), np.ones((2, 3)), 1e4)
    with pytest.raises(ValueError, match="tool_centres_m"):
        contact_nodes(np.zeros((4, 3)), np.zeros((2, 2)), 0.01)

"""The contact force a tracked deformation implies, and Young's modulus identified from it
(issue 14's stretch; Petit, Lippiello & Siciliano 2017, "Using physical modeling and RGB-D
registration for contact force sensing on deformable objects", whose idea the lecture's tracking
part leads to).

At (quasi-)static equilibrium the co-rotational FEM's nodal forces balance the external ones:
``f(x) = f_ext`` (``M u'' + D u' + f = f_ext`` with ``u'' = u' = 0``; the lecture's system). The
nodes a tool touches carry the tool's force, so the contact force the tracked shape ``x`` implies
is the sum of the elastic forces over those nodes:

    F_contact = sum_{i in C} f_i(x),    f_i the nodal force of ``R_e K_e (R_e^T x - x_0)``.

Everything else that acts on those nodes (their weight, the table under them) is left out: the
tool's nodes are above the table and their weight is small next to the force of a press.

Every ``K_e`` is proportional to E (for a fixed Poisson ratio), so ``f(x; E) = (E / E_0)
f(x; E_0)``: given the force a wrist sensor measures, E follows from one linear least-squares
fit over frames (:func:`identify_young_modulus`).
"""

from __future__ import annotations

import numpy as np

from .fem import CorotationalFem

__all__ = ["contact_nodes", "contact_force", "identify_young_modulus"]


def contact_nodes(x: np.ndarray, tool_centres_m: np.ndarray, radius_m: float, margin_m: float = 0.005) -> np.ndarray:
    """The nodes a spherical tool touches: within ``radius_m + margin_m`` of a centre.

    x : (N, 3) node positions, m; tool_centres_m : (K, 3) the tools' centres (the robot's
    kinematics), same frame, m. Returns sorted node indices."""
    x = np.asarray(x, dtype=float)
    c = np.atleast_2d(np.asarray(tool_centres_m, dtype=float))
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"x: expected shape (N, 3), got {x.shape}")
    if c.shape[1] != 3:
        raise ValueError(f"tool_centres_m: expected shape (K, 3), got {c.shape}")
    if radius_m <= 0 or margin_m < 0:
        raise ValueError(f"radius_m, margin_m: expected > 0 and >= 0, got {radius_m!r}, {margin_m!r}")
    d = np.linalg.norm(x[:, None, :] - c[None], axis=2).min(axis=1)
    return np.flatnonzero(d <= radius_m + margin_m)


def contact_force(fem: CorotationalFem, x: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    """The force (3,) N the tools exert on the object at the tracked shape ``x`` (N, 3) m: the sum
    of the co-rotational elastic forces over the touched ``nodes`` (module doc; zero when none)."""
    nodes = np.asarray(nodes, dtype=np.int64)
    if nodes.size == 0:
        return np.zeros(3)
    return fem.elastic_forces(x)[nodes].sum(axis=0)


def identify_young_modulus(f_model: np.ndarray, f_measured: np.ndarray, young_modulus_model_pa: float) -> tuple[float, float]:
    """E from the forces the model implies with ``young_modulus_model_pa`` and the measured ones.

    f_model, f_measured : (T, 3) N, frame by frame. Least squares on ``f_measured = s f_model``
    (``s = sum f_model . f_measured / sum |f_model|^2``), E = s E_model. Returns ``(E Pa, the
    fit's relative residual |f_measured - s f_model| / |f_measured|)``."""
    a = np.asarray(f_model, dtype=float).reshape(-1)
    b = np.asarray(f_measured, dtype=float).reshape(-1)
    if a.shape != b.shape or a.size == 0:
        raise ValueError(f"f_model, f_measured: expected two (T, 3) arrays of one shape, got {np.shape(f_model)} and "
                         f"{np.shape(f_measured)}")
    if young_modulus_model_pa <= 0:
        raise ValueError(f"young_modulus_model_pa: expected > 0, got {young_modulus_model_pa!r}")
    aa = float(a @ a)
    if aa == 0.0:
        raise ValueError("f_model: every force is zero (no frame with a contact to fit)")
    s = float(a @ b) / aa
    res = float(np.linalg.norm(b - s * a) / max(np.linalg.norm(b), 1e-300))
    return s * float(young_modulus_model_pa), res

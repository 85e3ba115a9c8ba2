"""Linear co-rotational finite elements on tetrahedra, integrated by implicit Euler and solved by
conjugate gradients: the physical model of the deformable-object tracker (issue 14).

References
----------
- Lecture 000 (Lippiello, "Robotic dynamic manipulation"), part "Real-time deformable object
  tracking" (Petit, Lippiello, Siciliano; RoDyMan): the "Finite Element Method (FEM)" slide
  (after slide 36/54): linear interpolation ``u(x) = N_e(x) u_hat`` over tetrahedra, Hooke's law
  ``sigma_e = C_e eps_e``, ``f_e = K_e u_hat`` with ``K_e`` from Young's modulus and Poisson's
  ratio, pre-computed; the co-rotational slide: ``f_e = R_e K_e (R_e x_hat - x_hat_0)`` with
  ``R_e`` from the decomposition of the deformation gradient; slide 40/54: the ODE
  ``M u'' + D u' + f = f_ext`` solved by "Euler implicit integration + conjugate gradient" (SOFA).
  The slide's ``R_e x_hat`` is ``R_e^T x_hat`` (``R_e^-1``) in the sources below: the current
  positions are rotated *back* into the rest frame before the rest positions are subtracted.
- Müller & Gross 2004, "Interactive virtual materials" (GI 2004), which we follow line by line:
  linear tetrahedral elements (``B_e``, ``K_e = V_e B_e^T C B_e``), the co-rotated ("warped")
  element force ``f_e = R_e K_e (R_e^-1 x - x_0)`` and stiffness ``K'_e = R_e K_e R_e^-1`` (the
  derivative of the rotation neglected), lumped mass, and the implicit Euler step with CG.
- The rotation: the polar decomposition ``F = R_e S`` of the deformation gradient
  ``F = D_s D_m^-1`` (Nesme, Payan & Faure 2005, "Efficient, physically plausible finite elements",
  SOFA's ``TetrahedronFEMForceField method="polar"``), computed by SVD ``F = U Sigma V^T``,
  ``R = U V^T``, with the reflection removed by negating the singular vector of the smallest
  singular value when ``det(U V^T) < 0`` (Irving, Teran & Fedkiw 2004, "Invertible finite
  elements"; SOFA's ``method="svd"``), so that an inverted element gets a proper rotation.
- The implicit step is Baraff & Witkin 1998 ("Large steps in cloth simulation": backward Euler
  with the forces linearised about the current state), which
  SOFA's ``EulerImplicitSolver`` implements, with SOFA's ``CGLinearSolver`` default of a fixed
  small iteration cap (25). Damping is Rayleigh's ``D = alpha M + beta K'`` (SOFA's
  ``rayleighMass`` and ``rayleighStiffness``).

Equation and slide numbers are given for the lecture only (it is in ``shared/papers``); the other
references are cited by name and section topic, their own numbering not checked here.

Conventions: nodes are rows, positions ``x`` (N, 3) m in any fixed frame (the tracker's
``world``); the 3N-vectors of the linear algebra are the rows flattened (``x.ravel()``, node i's
x, y, z at 3i, 3i + 1, 3i + 2). ``f`` is the *restoring* internal force of the ODE (it appears on
the left-hand side, ``f = K u`` at small strain); the force the element exerts on its nodes is
``-f``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..config import check_nonnegative, check_positive
from .tet_mesh import TetMesh

__all__ = [
    "FemMaterial",
    "ImplicitEulerSettings",
    "CgResult",
    "StepResult",
    "CorotationalFem",
    "lame_parameters",
    "elasticity_matrix",
    "shape_gradients",
    "strain_displacement_matrix",
    "element_stiffness",
    "deformation_gradients",
    "polar_rotations",
    "conjugate_gradient",
]


# ----------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class FemMaterial:
    """A homogeneous, isotropic linear-elastic material with Rayleigh damping.

    Attributes
    ----------
    young_modulus_pa : E, Pa (> 0). Bread dough is of the order of 1e4 Pa.
    poisson_ratio : nu, in [0, 0.5) (0.5 is incompressible, where ``lambda`` is infinite).
    density_kg_m3 : rho, kg/m^3 (> 0).
    rayleigh_mass : alpha of ``D = alpha M + beta K'``, 1/s (>= 0).
    rayleigh_stiffness : beta, s (>= 0).
    """

    young_modulus_pa: float = 2.0e4
    poisson_ratio: float = 0.4
    density_kg_m3: float = 1100.0
    rayleigh_mass: float = 0.0
    rayleigh_stiffness: float = 0.05

    def __post_init__(self) -> None:
        check_positive("FemMaterial.young_modulus_pa", self.young_modulus_pa)
        if not 0.0 <= self.poisson_ratio < 0.5:
            raise ValueError(f"FemMaterial.poisson_ratio: expected a value in [0, 0.5), got {self.poisson_ratio!r}")
        check_positive("FemMaterial.density_kg_m3", self.density_kg_m3)
        check_nonnegative("FemMaterial.rayleigh_mass", self.rayleigh_mass)
        check_nonnegative("FemMaterial.rayleigh_stiffness", self.rayleigh_stiffness)


@dataclass(frozen=True)
class ImplicitEulerSettings:
    """The time step and the linear solver of :meth:`CorotationalFem.step`.

    Attributes
    ----------
    dt_s : time step h, s (> 0).
    cg_iterations : the conjugate-gradient iteration cap (>= 1; SOFA's default is 25).
    cg_tolerance : stop when ``||r|| <= cg_tolerance ||b||`` (>= 0).
    jacobi : precondition CG with the diagonal of the system matrix (SOFA's ``CGLinearSolver``
        is unpreconditioned; the diagonal costs nothing and makes a capped CG more accurate).
    """

    dt_s: float = 0.01
    cg_iterations: int = 25
    cg_tolerance: float = 1e-6
    jacobi: bool = True

    def __post_init__(self) -> None:
        check_positive("ImplicitEulerSettings.dt_s", self.dt_s)
        if int(self.cg_iterations) != self.cg_iterations or self.cg_iterations < 1:
            raise ValueError(f"ImplicitEulerSettings.cg_iterations: expected an integer >= 1, got {self.cg_iterations!r}")
        check_nonnegative("ImplicitEulerSettings.cg_tolerance", self.cg_tolerance)


# ------------------------------------------------------------------- element-level functions
def lame_parameters(young_modulus_pa: float, poisson_ratio: float) -> tuple[float, float]:
    """Lamé's ``lambda = E nu / ((1 + nu)(1 - 2 nu))`` and ``mu = E / (2 (1 + nu))``, Pa."""
    E, nu = float(young_modulus_pa), float(poisson_ratio)
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def elasticity_matrix(young_modulus_pa: float, poisson_ratio: float) -> np.ndarray:
    """Hooke's ``sigma = C eps`` for an isotropic material (Müller & Gross 2004), (6, 6) Pa.

    Voigt order ``(xx, yy, zz, xy, yz, zx)`` with engineering shear strains ``gamma = 2 eps``.
    """
    lam, mu = lame_parameters(young_modulus_pa, poisson_ratio)
    C = np.zeros((6, 6))
    C[:3, :3] = lam
    C[np.arange(3), np.arange(3)] = lam + 2 * mu
    C[np.arange(3, 6), np.arange(3, 6)] = mu
    return C


def shape_gradients(X_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gradients of the linear shape functions and volumes of tetrahedra.

    The shape functions ``N_i(x) = a_i + b_i x + c_i y + d_i z`` interpolate the displacement,
    ``u(x) = N_e(x) u_hat`` (the lecture's FEM slide; Müller & Gross 2004): the rows
    ``(a_i, b_i, c_i, d_i)`` are the columns of ``P^-1`` with ``P = [[1, X_0^T], ..., [1, X_3^T]]``.

    Parameters
    ----------
    X_e : (..., 4, 3) rest positions of each tetrahedron's nodes, m.

    Returns
    -------
    grads : (..., 4, 3) ``grad N_i = (b_i, c_i, d_i)``, 1/m.
    volumes : (...,) signed volumes ``det(P) / 6``, m^3.
    """
    X_e = np.asarray(X_e, dtype=float)
    if X_e.shape[-2:] != (4, 3):
        raise ValueError(f"X_e: expected shape (..., 4, 3), got {X_e.shape}")
    P = np.concatenate([np.ones(X_e.shape[:-1] + (1,)), X_e], axis=-1)
    volumes = np.linalg.det(P) / 6.0
    if np.any(np.abs(volumes) < 1e-300):
        raise ValueError("X_e: degenerate (zero-volume) tetrahedron")
    grads = np.swapaxes(np.linalg.inv(P), -1, -2)[..., 1:]
    return grads, volumes


def strain_displacement_matrix(grads: np.ndarray) -> np.ndarray:
    """``eps = B_e u_hat`` (Müller & Gross 2004), (..., 6, 12) 1/m, Voigt order of
    :func:`elasticity_matrix`, ``u_hat`` the 12 nodal displacements node by node."""
    g = np.asarray(grads, dtype=float)
    B = np.zeros(g.shape[:-2] + (6, 12))
    for i in range(4):
        b, c, d = g[..., i, 0], g[..., i, 1], g[..., i, 2]
        col = 3 * i
        B[..., 0, col], B[..., 1, col + 1], B[..., 2, col + 2] = b, c, d
        B[..., 3, col], B[..., 3, col + 1] = c, b
        B[..., 4, col + 1], B[..., 4, col + 2] = d, c
        B[..., 5, col], B[..., 5, col + 2] = d, b
    return B


def element_stiffness(X_e: np.ndarray, young_modulus_pa: float, poisson_ratio: float) -> np.ndarray:
    """``K_e = V_e B_e^T C B_e`` (Müller & Gross 2004; the lecture's ``f_e = K_e u_hat``),
    (..., 12, 12) N/m, for tetrahedra with rest positions ``X_e`` (..., 4, 3) m."""
    grads, volumes = shape_gradients(X_e)
    B = strain_displacement_matrix(grads)
    C = elasticity_matrix(young_modulus_pa, poisson_ratio)
    return np.abs(volumes)[..., None, None] * (np.swapaxes(B, -1, -2) @ C @ B)


def deformation_gradients(x_e: np.ndarray, Dm_inv: np.ndarray) -> np.ndarray:
    """``F = D_s D_m^-1`` with ``D_s = [x_1 - x_0, x_2 - x_0, x_3 - x_0]`` (columns), (M, 3, 3).

    Parameters
    ----------
    x_e : (M, 4, 3) current node positions of each tetrahedron, m.
    Dm_inv : (M, 3, 3) inverses of the rest edge matrices ``D_m``, 1/m.
    """
    Ds = np.swapaxes(x_e[:, 1:] - x_e[:, :1], 1, 2)
    return Ds @ Dm_inv


def polar_rotations(F: np.ndarray) -> np.ndarray:
    """The rotation ``R`` of the polar decomposition ``F = R S`` (S symmetric), (M, 3, 3).

    By SVD, ``F = U Sigma V^T`` and ``R = U V^T``; where ``det(U V^T) = -1`` (an inverted or
    flattened element), the column of ``U`` of the smallest singular value is negated, which
    gives the nearest proper rotation (Irving et al. 2004).
    """
    U, _, Vt = np.linalg.svd(F)
    det = np.linalg.det(U @ Vt)
    U[det < 0, :, 2] *= -1.0  # numpy sorts the singular values in descending order: column 2 is the smallest
    return U @ Vt


# --------------------------------------------------------------------------------- the solver
@dataclass(frozen=True)
class CgResult:
    """``x`` of ``A x = b`` by :func:`conjugate_gradient`: ``iterations`` run, the final
    ``residual_norm`` ``||b - A x||`` (of the free entries) and whether the tolerance was met."""

    x: np.ndarray
    iterations: int
    residual_norm: float
    converged: bool


def conjugate_gradient(A: sp.spmatrix | np.ndarray, b: np.ndarray, *, max_iterations: int = 25,
                       tolerance: float = 1e-6, free: np.ndarray | None = None,
                       diagonal: np.ndarray | None = None) -> CgResult:
    """(Preconditioned) conjugate gradients for a symmetric positive-definite ``A`` (Hestenes &
    Stiefel 1952; Shewchuk 1994, "An introduction to the conjugate gradient method without the
    agonizing pain", B2-B3), from ``x = 0``.

    ``free`` (bool, len(b)) projects out the fixed entries as SOFA's ``FixedConstraint`` does
    (``projectResponse``): the residual and search directions are zero there, so those entries of
    ``x`` stay 0 and the system solved is ``A_ff x_f = b_f``. ``diagonal`` (len(b), > 0) is the
    Jacobi preconditioner ``diag(A)``; None runs plain CG. Stops after ``max_iterations`` or when
    ``||r|| <= tolerance ||b||``.
    """
    b = np.asarray(b, dtype=float)
    mask = np.ones(len(b), dtype=bool) if free is None else np.asarray(free, dtype=bool)
    if mask.shape != b.shape:
        raise ValueError(f"free: expected shape {b.shape}, got {mask.shape}")
    inv_diag = None
    if diagonal is not None:
        d = np.asarray(diagonal, dtype=float)
        if d.shape != b.shape or np.any(d[mask] <= 0):
            raise ValueError(f"diagonal: expected {b.shape} positive entries, got shape {d.shape}")
        inv_diag = np.where(mask, 1.0 / np.where(d > 0, d, 1.0), 0.0)
    x = np.zeros_like(b)
    r = np.where(mask, b, 0.0)
    b_norm = float(np.linalg.norm(r))
    if b_norm == 0.0:
        return CgResult(x=x, iterations=0, residual_norm=0.0, converged=True)
    z = r * inv_diag if inv_diag is not None else r
    p = z.copy()
    rz = float(r @ z)
    r_norm, it = b_norm, 0
    while it < max_iterations and r_norm > tolerance * b_norm:
        Ap = A @ p
        Ap[~mask] = 0.0
        pAp = float(p @ Ap)
        if pAp <= 0.0:  # not positive definite along p (should not happen): stop with what we have
            break
        alpha = rz / pAp
        x += alpha * p
        r -= alpha * Ap
        it += 1
        r_norm = float(np.linalg.norm(r))
        z = r * inv_diag if inv_diag is not None else r
        rz_new = float(r @ z)
        p = z + (rz_new / rz) * p
        rz = rz_new
    return CgResult(x=x, iterations=it, residual_norm=r_norm, converged=r_norm <= tolerance * b_norm)


@dataclass(frozen=True)
class StepResult:
    """One implicit Euler step: the new positions ``x`` (N, 3) m and velocities ``v`` (N, 3) m/s,
    and the CG solve that produced them."""

    x: np.ndarray
    v: np.ndarray
    cg: CgResult


class CorotationalFem:
    """A co-rotational linear FEM of a tetrahedral mesh (Müller & Gross 2004).

    Everything that depends on the rest shape is computed once here (the lecture's "can be
    pre-computed"): the element stiffness ``K_e``, the rest edge matrices' inverses
    ``D_m^-1``, the lumped nodal masses and the sparsity pattern of the assembled 3N x 3N
    stiffness, so that one step costs the rotations (a batched 3 x 3 SVD), the rotated element
    matrices, one sparse assembly (a ``bincount`` into the fixed CSR pattern) and a capped CG.

    Parameters
    ----------
    mesh : the rest shape (nodes m, positively oriented tetrahedra).
    material : E, nu, rho and Rayleigh damping.
    fixed : indices of nodes held in place (their velocity is kept 0), or a (N,) bool mask.
    backend : ``"numpy"`` (the vectorised code of this module, which reads against the
        equations), ``"numba"`` (the same equations in the compiled loops of
        :mod:`._fem_kernels`, several times faster) or ``"auto"`` (Numba where installed).
    """

    def __init__(self, mesh: TetMesh, material: FemMaterial = FemMaterial(), fixed: np.ndarray | None = None,
                 backend: str = "auto") -> None:
        if backend not in ("auto", "numpy", "numba"):
            raise ValueError(f"backend: expected 'auto', 'numpy' or 'numba', got {backend!r}")
        if backend == "auto":
            import importlib.util

            backend = "numba" if importlib.util.find_spec("numba") is not None else "numpy"
        self.backend = backend
        self.mesh, self.material = mesh, material
        X = np.asarray(mesh.nodes, dtype=float)
        tets = np.asarray(mesh.tets, dtype=np.int64)
        self.n_nodes, self.n_tets = len(X), len(tets)
        self.X0 = X
        self.X_e = X[tets]  # (M, 4, 3) x_hat_0 of each element
        grads, vol = shape_gradients(self.X_e)
        if np.any(vol <= 0):
            raise ValueError("mesh.tets: expected positively oriented tetrahedra (see tet_mesh.orient_tets)")
        self.volumes = vol
        self.K_e = element_stiffness(self.X_e, material.young_modulus_pa, material.poisson_ratio)  # (M, 12, 12)
        Dm = np.swapaxes(self.X_e[:, 1:] - self.X_e[:, :1], 1, 2)
        self.Dm_inv = np.linalg.inv(Dm)
        # lumped mass: a quarter of each element's mass rho V_e on each of its nodes
        self.node_mass = np.bincount(tets.ravel(), weights=np.repeat(material.density_kg_m3 * vol / 4.0, 4),
                                     minlength=self.n_nodes)
        self.mass_diag = np.repeat(self.node_mass, 3)  # (3N,) diagonal of M
        self.fixed = self._fixed_mask(fixed)
        self.free_dofs = np.repeat(~self.fixed, 3)
        # the element DOFs (M, 12) and the CSR pattern of the assembled matrix
        self.dofs = (3 * tets[:, :, None] + np.arange(3)).reshape(self.n_tets, 12)
        n = 3 * self.n_nodes
        keys = (self.dofs[:, :, None] * n + self.dofs[:, None, :]).ravel()
        uniq, self._scatter = np.unique(keys, return_inverse=True)
        self._scatter = self._scatter.ravel()
        self._indices = (uniq % n).astype(np.int32)
        self._indptr = np.searchsorted(uniq // n, np.arange(n + 1)).astype(np.int32)
        self._diag_pos = np.searchsorted(uniq, np.arange(n) * (n + 1))
        self._nnz = len(uniq)
        self._tets = tets
        self._pos = self._scatter.reshape(self.n_tets, 144)
        if backend == "numba":
            from . import _fem_kernels

            self._kernel = _fem_kernels.corotational_pass

    def _fixed_mask(self, fixed: np.ndarray | None) -> np.ndarray:
        mask = np.zeros(self.n_nodes, dtype=bool)
        if fixed is None:
            return mask
        f = np.asarray(fixed)
        if f.dtype == bool:
            if f.shape != (self.n_nodes,):
                raise ValueError(f"fixed: expected a bool mask of shape ({self.n_nodes},), got {f.shape}")
            return f.copy()
        if f.size and (f.min() < 0 or f.max() >= self.n_nodes):
            raise ValueError(f"fixed: expected node indices in [0, {self.n_nodes}), got [{f.min()}, {f.max()}]")
        mask[f.astype(np.int64)] = True
        return mask

    # ------------------------------------------------------------------------- forces
    def _check_x(self, name: str, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_nodes, 3):
            raise ValueError(f"{name}: expected shape ({self.n_nodes}, 3), got {x.shape}")
        return x

    def rotations(self, x: np.ndarray) -> np.ndarray:
        """``R_e`` of every element at positions ``x`` (N, 3) m: :func:`polar_rotations` of the
        deformation gradients, (M, 3, 3)."""
        x = self._check_x("x", x)
        if self.backend == "numba":
            return self._corotate(x, 0.0)[0]
        return polar_rotations(deformation_gradients(x[self.mesh.tets], self.Dm_inv))

    def _corotate(self, x: np.ndarray, c_blocks: float) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """``R_e`` (M, 3, 3), ``f`` (3N,) and the CSR data of ``c_blocks K'`` (None if 0) at ``x``."""
        if self.backend == "numba":
            R = np.empty((self.n_tets, 3, 3))
            f = np.zeros(3 * self.n_nodes)
            data = np.zeros(self._nnz)
            self._kernel(np.ascontiguousarray(x), self._tets, self.X_e, self.Dm_inv, self.K_e, self._pos,
                         float(c_blocks), R, f, data)
            return R, f, (data if c_blocks != 0.0 else None)
        R = polar_rotations(deformation_gradients(x[self.mesh.tets], self.Dm_inv))
        f = self.elastic_forces(x, R).ravel()
        data = None
        if c_blocks != 0.0:
            data = np.bincount(self._scatter, weights=self._rotated_blocks(R).ravel(), minlength=self._nnz) * c_blocks
        return R, f, data

    def _local_displacements(self, x: np.ndarray, R: np.ndarray) -> np.ndarray:
        # R_e^T x_hat - x_hat_0, (M, 4, 3): the current nodes rotated back into the rest frame
        x_e = x[self.mesh.tets]
        return np.einsum("mba,mib->mia", R, x_e) - self.X_e

    def elastic_forces(self, x: np.ndarray, R: np.ndarray | None = None) -> np.ndarray:
        """The restoring force ``f`` of ``M u'' + D u' + f = f_ext``, (N, 3) N.

        Per element ``f_e = R_e K_e (R_e^T x_hat - x_hat_0)`` (Müller & Gross 2004; the
        lecture's co-rotational slide), summed into the nodes. ``R`` (M, 3, 3) defaults to
        :meth:`rotations` of ``x``.
        """
        x = self._check_x("x", x)
        if R is None and self.backend == "numba":
            return self._corotate(x, 0.0)[1].reshape(self.n_nodes, 3)
        R = self.rotations(x) if R is None else R
        u_loc = self._local_displacements(x, R).reshape(self.n_tets, 12)
        g = np.einsum("mij,mj->mi", self.K_e, u_loc).reshape(self.n_tets, 4, 3)  # K_e (R^T x - x_0)
        f_e = np.einsum("mab,mib->mia", R, g)  # R_e K_e (R^T x - x_0)
        return np.bincount(self.dofs.ravel(), weights=f_e.ravel(), minlength=3 * self.n_nodes).reshape(self.n_nodes, 3)

    def elastic_energy(self, x: np.ndarray, R: np.ndarray | None = None) -> float:
        """``sum_e 1/2 u_e^T K_e u_e`` with ``u_e = R_e^T x_hat - x_hat_0``, J."""
        x = self._check_x("x", x)
        R = self.rotations(x) if R is None else R
        u = self._local_displacements(x, R).reshape(self.n_tets, 12)
        return 0.5 * float(np.einsum("mi,mij,mj->", u, self.K_e, u))

    def stiffness_matrix(self, R: np.ndarray) -> sp.csr_matrix:
        """The assembled co-rotated stiffness ``K' = sum_e R_e K_e R_e^T`` (Müller & Gross 2004,
        the derivative of ``R_e`` neglected), (3N, 3N) CSR, N/m."""
        return self._csr(self._rotated_blocks(R))

    def _rotated_blocks(self, R: np.ndarray) -> np.ndarray:
        # R12 K_e R12^T with R12 = diag(R_e, R_e, R_e, R_e): 3 x 3 block (i, j) is R_e K_ij R_e^T
        Kb = self.K_e.reshape(self.n_tets, 4, 3, 4, 3)
        RK = np.einsum("mab,mibjc->miajc", R, Kb)
        return np.einsum("miajc,mdc->miajd", RK, R).reshape(self.n_tets, 12, 12)

    def _csr(self, blocks: np.ndarray, diag_add: np.ndarray | None = None) -> sp.csr_matrix:
        n = 3 * self.n_nodes
        data = np.bincount(self._scatter, weights=blocks.ravel(), minlength=self._nnz)
        if diag_add is not None:
            data[self._diag_pos] += diag_add
        return sp.csr_matrix((data, self._indices, self._indptr), shape=(n, n))

    # ----------------------------------------------------------------------------- time step
    def step(self, x: np.ndarray, v: np.ndarray, f_ext: np.ndarray | None = None,
             settings: ImplicitEulerSettings = ImplicitEulerSettings(), *,
             ext_stiffness: np.ndarray | None = None) -> StepResult:
        """One implicit (backward) Euler step of ``M u'' + D u' + f(x) = f_ext`` (lecture slide
        40/54; Baraff & Witkin 1998).

        With ``h = dt``, ``v+ = v + dv``, ``x+ = x + h v+`` and the forces linearised about ``x``
        (``f(x+) ~ f(x) + K' h v+``, ``f_ext(x+) ~ f_ext(x) - K_s h v+``), the step solves

            (M + h D + h^2 (K' + K_s)) dv = h (f_ext - f(x) - D v - h (K' + K_s) v)

        by :func:`conjugate_gradient`, with ``D = alpha M + beta K'`` (Rayleigh) and ``K_s`` the
        stiffness of the external springs, ``diag(ext_stiffness)`` (the tracker's
        correspondence springs ``f_ext = k (p - x)``, whose derivative is ``-k I``). Fixed nodes
        keep ``v = 0``.

        Parameters
        ----------
        x, v : (N, 3) positions m and velocities m/s.
        f_ext : (N, 3) external forces at ``x``, N (None: 0).
        settings : h and the CG cap.
        ext_stiffness : (N,) isotropic stiffness of the external force at each node, N/m
            (None: 0, an external force that does not depend on ``x``).
        """
        x = self._check_x("x", x)
        v = self._check_x("v", v)
        f_ext = np.zeros_like(x) if f_ext is None else self._check_x("f_ext", f_ext)
        h = float(settings.dt_s)
        alpha, beta = self.material.rayleigh_mass, self.material.rayleigh_stiffness
        c = h * beta + h * h
        # R_e, f(x) and c K' (K' = sum_e R_e K_e R_e^T) in one pass over the elements
        R, f, data = self._corotate(x, c)
        n = 3 * self.n_nodes
        ks = np.zeros(n) if ext_stiffness is None else np.repeat(self._check_k(ext_stiffness), 3)
        vf = v.ravel()
        Kv = (sp.csr_matrix((data, self._indices, self._indptr), shape=(n, n)) @ vf) / c  # K' v
        Dv = alpha * self.mass_diag * vf + beta * Kv
        b = h * (f_ext.ravel() - f - Dv - h * (Kv + ks * vf))
        # A = M + h D + h^2 (K' + K_s) = (1 + h alpha) M + (h beta + h^2) K' + h^2 K_s
        data[self._diag_pos] += (1 + h * alpha) * self.mass_diag + h * h * ks
        A = sp.csr_matrix((data, self._indices, self._indptr), shape=(n, n))
        cg = conjugate_gradient(A, b, max_iterations=int(settings.cg_iterations), tolerance=settings.cg_tolerance,
                                free=self.free_dofs, diagonal=A.diagonal() if settings.jacobi else None)
        v_new = np.where(self.free_dofs, vf + cg.x, 0.0).reshape(self.n_nodes, 3)
        return StepResult(x=x + h * v_new, v=v_new, cg=cg)

    def _check_k(self, k: np.ndarray) -> np.ndarray:
        k = np.asarray(k, dtype=float)
        if k.shape != (self.n_nodes,) or np.any(k < 0):
            raise ValueError(f"ext_stiffness: expected shape ({self.n_nodes},) with entries >= 0, got shape {k.shape}")
        return k

    def static_solve(self, f_ext: np.ndarray, x: np.ndarray | None = None, iterations: int = 10,
                     tolerance_n: float = 1e-9) -> np.ndarray:
        """The equilibrium ``f(x) = f_ext`` by Newton-like iterations with the co-rotated stiffness
        ``K'(R(x)) dx = f_ext - f(x)`` on the free nodes (a direct sparse solve), (N, 3) m.

        ``x`` starts at the rest shape unless given; stops after ``iterations`` or when the
        largest free residual force is below ``tolerance_n`` N.
        """
        from scipy.sparse.linalg import spsolve

        f_ext = self._check_x("f_ext", f_ext)
        x = self.X0.copy() if x is None else self._check_x("x", x).copy()
        free = np.flatnonzero(self.free_dofs)
        for _ in range(int(iterations)):
            R = self.rotations(x)
            r = (f_ext - self.elastic_forces(x, R)).ravel()[free]
            if np.max(np.abs(r)) < tolerance_n:
                break
            K = self.stiffness_matrix(R)[free][:, free]
            dx = np.zeros(3 * self.n_nodes)
            dx[free] = spsolve(K.tocsc(), r)
            x = x + dx.reshape(self.n_nodes, 3)
        return x

"""Hierarchical task composition for an aerial manipulator (lecture papers/000, "Aerial Visual
Manipulation"; Lippiello et al., "Hybrid visual servoing with hierarchical task composition
for aerial manipulation", RA-L 2016).

The system: an underactuated multirotor carrying an n-joint arm. Its controlled velocity is
``xi = (q', v, omega_z)`` (n + 4): joint rates (rad/s), the vehicle's linear velocity (m/s)
and yaw rate (rad/s), both in the vehicle's body frame. The roll and pitch rates
``omega_bar = (omega_x, omega_y)`` (rad/s) are not commanded (the vehicle tilts to
accelerate) but are measured (IMU), and enter each task as a known disturbance.

The slide's laws, each task in the null space of the ones above::

    xi'   = J_m^+ (-lambda_1 e_m + Lbar_m_omega omega_bar) + (I_{n+4} - J_m^+ J_m) xi'_2    (main)
    xi'_2 = J_c^+ (L_omega_bar omega_bar - lambda_2 e_c) + (I_{n+4} - J_c^+ J_c) xi'_3       (task 2)
    xi'_3 = (q'_g^T, 0_4^T)^T,
    q'_g  = J_t^+ (-lambda_3 (t_bar - t_bar_0)) + (I_n - J_t^+ J_t) q'_l                   (task 3)
    q'_l,i = -lambda_4 (q_i - (q_m,i + q_M,i) / 2)                                           (task 4)

with the error kinematics of the main task (slide "Visual error kinematics")::

    e_m' = (L_mr  -L_mo_v  -L_mo_wz) (q', v, omega_z) - (L_mo_wx  L_mo_wy) (omega_x, omega_y)
         = J_m xi - Lbar_m_omega omega_bar

(``s_mr`` of the points carried by the arm moves with the joints, ``s_mr' = L_mr q'``; ``s_mo``
of the target moves with the vehicle, ``s_mo' = L_mo (v, omega)``), so that the main law gives
``e_m' = -lambda_1 e_m`` when ``J_m`` has full row rank.

Composition. This module implements the slide's *successive* form only: every level is
``xi'_i = J_i^+ x'_i + N_i xi'_{i+1}`` with ``N_i = I - J_i^+ J_i`` the projector onto the null
space of task i alone. It is not the augmented-Jacobian form of Siciliano & Slotine (1991),
which projects task i into the null space of the stacked Jacobian of *all* tasks above it.
With the slide's form task 1 is never disturbed by the tasks below it
(``J_1 xi' = J_1 J_1^+ x'_1``, whatever they ask), and each level i keeps its own task against
the levels below it (``J_i xi'_i = J_i J_i^+ x'_i``); a task below the second is not
guaranteed to leave the tasks two levels up undisturbed (``N_1 N_2`` is not a projector onto
the joint null space unless the two commute).

Pseudo-inverses are Moore-Penrose through the SVD; ``rank_tol`` (relative to the largest
singular value) sets the singular values treated as zero, so that a task losing rank does not
command unbounded velocities and its null space grows by the lost directions.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..config import check_nonnegative
from ..types import as_vector

__all__ = [
    "RANK_TOL",
    "pinv",
    "null_space",
    "prioritized_levels",
    "prioritized_velocity",
    "underactuated_split",
    "underactuated_error_jacobian",
    "main_task_velocity",
    "points_task_velocity",
    "cog_task_velocity",
    "dexterity_velocity",
]

RANK_TOL = 1e-9
"""Default relative rank tolerance of :func:`pinv` and :func:`null_space`."""

_CONTROLLED = [0, 1, 2, 5]  # (v_x, v_y, v_z, omega_z) of the twist (v, omega)
_UNCONTROLLED = [3, 4]  # (omega_x, omega_y)


def _matrix(name: str, J, cols: int | None = None) -> np.ndarray:
    J = np.asarray(J, dtype=float)
    if J.ndim == 1:
        J = J[None, :]
    if J.ndim != 2 or (cols is not None and J.shape[1] != cols):
        want = f"(k, {cols})" if cols is not None else "(k, n)"
        raise ValueError(f"{name}: expected a {want} matrix, got shape {np.shape(J)}")
    if not np.all(np.isfinite(J)):
        raise ValueError(f"{name}: expected finite entries, got NaN or inf")
    return J


def _svd_rank(J: np.ndarray, rank_tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    check_nonnegative("rank_tol", rank_tol)
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    r = int(np.sum(s > rank_tol * s[0])) if s.size and s[0] > 0 else 0
    return U, s, Vt, r


def pinv(J: np.ndarray, rank_tol: float = RANK_TOL) -> np.ndarray:
    """Moore-Penrose pseudo-inverse ``J^+`` (n, k) of ``J`` (k, n), singular values below
    ``rank_tol * s_max`` treated as zero.

    >>> np.round(pinv([[2.0, 0.0], [0.0, 1e-12]]), 3)
    array([[0.5, 0. ],
           [0. , 0. ]])
    """
    J = _matrix("J", J)
    U, s, Vt, r = _svd_rank(J, rank_tol)
    return (Vt[:r].T / s[:r]) @ U[:, :r].T


def null_space(J: np.ndarray, rank_tol: float = RANK_TOL) -> np.ndarray:
    """The projector ``N = I - J^+ J`` (n, n) onto the null space of ``J`` (k, n).

    Computed as ``I - V_r V_r^T`` from the SVD (the rows of ``V_r^T`` span the row space of
    ``J`` to the rank ``rank_tol`` decides), so ``N`` is symmetric and idempotent and
    ``J N = 0`` to rounding. ``servo.redundant.null_space_projector`` is the same projector
    at NumPy's default tolerance.

    Parameters
    ----------
    J : (k, n) task Jacobian (any units: the projector is dimensionless).
    rank_tol : relative tolerance on the singular values (>= 0).

    Returns
    -------
    N : (n, n).

    Examples
    --------
    >>> N = null_space([[1.0, 1.0, 0.0]])
    >>> np.round(N, 3)
    array([[ 0.5, -0.5,  0. ],
           [-0.5,  0.5,  0. ],
           [ 0. ,  0. ,  1. ]])
    """
    J = _matrix("J", J)
    _, _, Vt, r = _svd_rank(J, rank_tol)
    return np.eye(J.shape[1]) - Vt[:r].T @ Vt[:r]


def _check_tasks(tasks: Sequence[tuple[np.ndarray, np.ndarray]]) -> list[tuple[np.ndarray, np.ndarray]]:
    if len(tasks) == 0:
        raise ValueError("tasks: expected at least one (J_i, xdot_i) pair, got none")
    out, n = [], None
    for i, task in enumerate(tasks):
        if len(task) != 2:
            raise ValueError(f"tasks[{i}]: expected a (J_i, xdot_i) pair, got {len(task)} items")
        J = _matrix(f"tasks[{i}] J", task[0], n)
        n = J.shape[1]
        out.append((J, as_vector(f"tasks[{i}] xdot", task[1], J.shape[0])))
    return out


def prioritized_levels(tasks: Sequence[tuple[np.ndarray, np.ndarray]], rank_tol: float = RANK_TOL) -> list[np.ndarray]:
    """The slide's recursion, level by level: ``xi'_i = J_i^+ x'_i + N_i xi'_{i+1}``.

    Parameters
    ----------
    tasks : sequence of ``(J_i, xdot_i)``, highest priority first: ``J_i`` (k_i, n) and the
        task velocity it should produce ``xdot_i`` (k_i,) (the bracket of the slide's law,
        e.g. ``-lambda_1 e_m + Lbar_m_omega omega_bar``). A velocity proposed as such (the
        slide's ``xi'_3``) is the task ``(I_n, xi'_3)``.
    rank_tol : relative rank tolerance of every pseudo-inverse.

    Returns
    -------
    levels : list of (n,) ``[xi'_1, xi'_2, ..., xi'_k]``; ``xi'_1`` is the command,
        ``xi'_k = J_k^+ x'_k``.
    """
    tasks = _check_tasks(tasks)
    levels = [pinv(tasks[-1][0], rank_tol) @ tasks[-1][1]]
    for J, xdot in reversed(tasks[:-1]):
        levels.insert(0, pinv(J, rank_tol) @ xdot + null_space(J, rank_tol) @ levels[0])
    return levels


def prioritized_velocity(tasks: Sequence[tuple[np.ndarray, np.ndarray]], rank_tol: float = RANK_TOL) -> np.ndarray:
    """The slide's prioritised composition (module doc):
    ``xi' = J_1^+ x'_1 + N_1 (J_2^+ x'_2 + N_2 (J_3^+ x'_3 + ...))``.

    Parameters
    ----------
    tasks : sequence of ``(J_i (k_i, n), xdot_i (k_i,))``, highest priority first.
    rank_tol : relative rank tolerance of every pseudo-inverse.

    Returns
    -------
    xi_dot : (n,) in the units of the columns of ``J_i``.

    Examples
    --------
    Task 1 fixes the first coordinate; task 2 asks for a sum of 2. The slide's form projects
    task 2's own solution ``J_2^+ x'_2 = (1, 1)``, so only its second coordinate survives: the
    sum is 1.5 (the augmented-Jacobian form would give (0.5, 1.5) and reach 2):

    >>> J1, J2 = np.array([[1.0, 0.0]]), np.array([[1.0, 1.0]])
    >>> xi = prioritized_velocity([(J1, [0.5]), (J2, [2.0])])
    >>> np.round(xi, 3), float((J1 @ xi)[0]), float((J2 @ xi)[0])
    (array([0.5, 1. ]), 0.5, 1.5)
    """
    return prioritized_levels(tasks, rank_tol)[0]


def underactuated_split(L: np.ndarray, V_cam_body: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Split the twist columns of ``L`` into the controlled ``(v, omega_z)`` and the measured
    but uncontrolled ``(omega_x, omega_y)`` of a multirotor.

    Parameters
    ----------
    L : (k, 6) Jacobian of k features with respect to the vehicle's twist
        ``(v_x, v_y, v_z, omega_x, omega_y, omega_z)`` in its body frame (z the thrust axis).
    V_cam_body : optional (6, 6) twist transform from the body frame to the camera frame
        (``v_cam = V_cam_body v_body``); given, ``L`` is a camera-twist interaction matrix
        (features of :mod:`vismanip.features`) and is first mapped to ``L V_cam_body``.

    Returns
    -------
    L_v_wz : (k, 4) columns ``(v_x, v_y, v_z, omega_z)``.
    L_wx_wy : (k, 2) columns ``(omega_x, omega_y)``.

    Examples
    --------
    >>> L_v_wz, L_wx_wy = underactuated_split(np.arange(12.0).reshape(2, 6))
    >>> L_v_wz, L_wx_wy
    (array([[ 0.,  1.,  2.,  5.],
           [ 6.,  7.,  8., 11.]]), array([[ 3.,  4.],
           [ 9., 10.]]))
    """
    L = _matrix("L", L, 6)
    if V_cam_body is not None:
        V = np.asarray(V_cam_body, dtype=float)
        if V.shape != (6, 6):
            raise ValueError(f"V_cam_body: expected a (6, 6) twist transform, got shape {V.shape}")
        L = L @ V
    return L[:, _CONTROLLED], L[:, _UNCONTROLLED]


def underactuated_error_jacobian(
    L_r: np.ndarray, L_o: np.ndarray, V_cam_body: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """``J`` and ``Lbar_omega`` of the error ``e = s_r - s_o``: ``e' = J xi - Lbar_omega omega_bar``.

    The slide's ``J_m = (L_mr  -L_mo_v  -L_mo_wz)`` and ``Lbar_m_omega = (L_mo_wx  L_mo_wy)``
    (the same for the image points' task 2, ``J_c`` and ``L_omega_bar``).

    Parameters
    ----------
    L_r : (k, n) Jacobian of the carried points' features with respect to the joint rates
        (``s_r' = L_r q'``; a camera on the vehicle sees the arm move with the joints only).
    L_o : (k, 6) Jacobian of the target's features with respect to the vehicle's twist in
        its body frame, or a camera-twist interaction matrix with ``V_cam_body``
        (:func:`underactuated_split`).

    Returns
    -------
    J : (k, n + 4) with respect to ``xi = (q', v, omega_z)``.
    Lbar_omega : (k, 2) with respect to ``omega_bar = (omega_x, omega_y)``.

    Examples
    --------
    >>> J, Lw = underactuated_error_jacobian(np.ones((6, 3)), np.eye(6))
    >>> J.shape, Lw.shape, (J[5, 3:] + 0.0).tolist(), Lw[3:5].tolist()  # the yaw row; roll, pitch
    ((6, 7), (6, 2), [0.0, 0.0, 0.0, -1.0], [[1.0, 0.0], [0.0, 1.0]])
    """
    L_r = _matrix("L_r", L_r)
    L_o = _matrix("L_o", L_o, 6)
    if L_r.shape[0] != L_o.shape[0]:
        raise ValueError(f"L_r: expected {L_o.shape[0]} rows like L_o, got shape {L_r.shape}")
    L_v_wz, L_wx_wy = underactuated_split(L_o, V_cam_body)
    return np.hstack([L_r, -L_v_wz]), L_wx_wy


def _task_law(names: tuple[str, ...], J, e, L_w, omega_bar, lambda_: float, xi_next, rank_tol: float) -> np.ndarray:
    """``J^+ (L_w omega_bar - lambda e) + (I - J^+ J) xi_next`` (the slide's main and task-2
    form); ``names`` = the argument names (J, e, L_w, lambda, xi_next) for the errors."""
    J_name, e_name, L_name, lam_name, xi_name = names
    check_nonnegative(lam_name, lambda_)
    J = _matrix(J_name, J)
    k, n = J.shape
    e = as_vector(e_name, e, k)
    L_w = _matrix(L_name, L_w, 2)
    if L_w.shape[0] != k:
        raise ValueError(f"{L_name}: expected ({k}, 2) like the {k} rows of {J_name}, got shape {L_w.shape}")
    omega_bar = as_vector("omega_bar", omega_bar, 2)
    xi_next = np.zeros(n) if xi_next is None else as_vector(xi_name, xi_next, n)
    return pinv(J, rank_tol) @ (L_w @ omega_bar - lambda_ * e) + null_space(J, rank_tol) @ xi_next


def main_task_velocity(J_m, e_m, L_m_omega_bar, omega_bar, lambda_1: float, xi2=None, rank_tol: float = RANK_TOL) -> np.ndarray:
    """The slide's main task: ``xi' = J_m^+ (-lambda_1 e_m + Lbar_m_omega omega_bar) + (I - J_m^+ J_m) xi'_2``.

    Parameters
    ----------
    J_m : (6, n+4) from :func:`underactuated_error_jacobian` (moment features' L).
    e_m : (6,) ``s_mr - s_mo`` (:func:`vismanip.features.moments.moment_feature_error`).
    L_m_omega_bar : (6, 2) the moments' columns of ``(omega_x, omega_y)``.
    omega_bar : (2,) measured roll and pitch rates (omega_x, omega_y), rad/s, body frame.
    lambda_1 : gain, 1/s (>= 0).
    xi2 : (n+4,) the lower tasks' velocity ``xi'_2`` (:func:`points_task_velocity`); None: 0.

    Returns
    -------
    xi_dot : (n+4,) ``(q' rad/s, v m/s, omega_z rad/s)``; ``e_m' = -lambda_1 e_m`` when
        ``J_m`` has rank 6.

    Examples
    --------
    >>> J = np.hstack([np.eye(6), np.zeros((6, 1))]); Lw = np.zeros((6, 2))
    >>> np.round(main_task_velocity(J, np.ones(6), Lw, [0.0, 0.0], 2.0, xi2=np.ones(7)), 3)
    array([-2., -2., -2., -2., -2., -2.,  1.])
    """
    return _task_law(("J_m", "e_m", "L_m_omega_bar", "lambda_1", "xi2"), J_m, e_m, L_m_omega_bar, omega_bar, lambda_1, xi2, rank_tol)


def points_task_velocity(J_c, e_c, L_omega_bar, omega_bar, lambda_2: float, xi3=None, rank_tol: float = RANK_TOL) -> np.ndarray:
    """The slide's task 2: ``xi'_2 = J_c^+ (L_omega_bar omega_bar - lambda_2 e_c) + (I - J_c^+ J_c) xi'_3``.

    Parameters
    ----------
    J_c : (2N, n+4) the image points' error Jacobian (:func:`underactuated_error_jacobian`
        with the points' L).
    e_c : (2N,) image-point error (carried points minus target points, normalised coords).
    L_omega_bar : (2N, 2) its ``(omega_x, omega_y)`` columns.
    omega_bar : (2,) measured roll and pitch rates, rad/s.
    lambda_2 : gain, 1/s (>= 0).
    xi3 : (n+4,) ``xi'_3 = (q'_g, 0_4)`` (:func:`cog_task_velocity`); None: 0.

    Returns
    -------
    xi2 : (n+4,).
    """
    return _task_law(("J_c", "e_c", "L_omega_bar", "lambda_2", "xi3"), J_c, e_c, L_omega_bar, omega_bar, lambda_2, xi3, rank_tol)


def cog_task_velocity(J_t, t_bar, t_bar_0, lambda_3: float, q_l=None, rank_tol: float = RANK_TOL) -> np.ndarray:
    """The slide's task 3: ``q'_g = J_t^+ (-lambda_3 (t_bar - t_bar_0)) + (I_n - J_t^+ J_t) q'_l``.

    The slide's text reads ``J_t^+ (-lambda_3 t_bar - t_bar_0)``; we read the bracket as the
    proportional law on the error ``t_bar - t_bar_0`` (the only reading in consistent units:
    ``t_bar`` is a position, m, ``lambda_3 t_bar`` a velocity).

    Parameters
    ----------
    J_t : (k, n) Jacobian of the arm's centre of gravity offset ``t_bar`` with respect to the
        joints, m/rad (k = 2: its horizontal offset from the vehicle's vertical axis).
    t_bar : (k,) the arm's centre-of-gravity offset in the vehicle's body frame, m.
    t_bar_0 : (k,) its desired value (zeros: right under the vehicle), m.
    lambda_3 : gain, 1/s (>= 0).
    q_l : (n,) ``q'_l`` of task 4 (:func:`dexterity_velocity`); None: 0.

    Returns
    -------
    q_g : (n,) rad/s; the slide's ``xi'_3`` is ``np.concatenate([q_g, np.zeros(4)])``.

    Examples
    --------
    >>> J_t = np.array([[1.0, 0.0, 0.0]])
    >>> np.round(cog_task_velocity(J_t, [0.1], [0.0], 2.0, q_l=[1.0, 1.0, 1.0]), 3)
    array([-0.2,  1. ,  1. ])
    """
    check_nonnegative("lambda_3", lambda_3)
    J_t = _matrix("J_t", J_t)
    k, n = J_t.shape
    e = as_vector("t_bar", t_bar, k) - as_vector("t_bar_0", t_bar_0, k)
    q_l = np.zeros(n) if q_l is None else as_vector("q_l", q_l, n)
    return pinv(J_t, rank_tol) @ (-lambda_3 * e) + null_space(J_t, rank_tol) @ q_l


def dexterity_velocity(q, q_min, q_max, lambda_4: float) -> np.ndarray:
    """The slide's task 4: ``q'_l,i = -lambda_4 (q_i - (q_m,i + q_M,i) / 2)``, toward mid-range.

    Parameters
    ----------
    q, q_min, q_max : (n,) joint positions and limits, rad (``q_min < q_max``).
    lambda_4 : gain, 1/s (>= 0).

    Returns
    -------
    q_l : (n,) rad/s.

    Examples
    --------
    >>> dexterity_velocity([0.5, -1.0], [-1.0, -2.0], [1.0, 2.0], 2.0)
    array([-1.,  2.])
    """
    check_nonnegative("lambda_4", lambda_4)
    q = as_vector("q", q)
    q_min, q_max = as_vector("q_min", q_min, len(q)), as_vector("q_max", q_max, len(q))
    if np.any(q_min >= q_max):
        raise ValueError(f"q_min: expected q_min < q_max per joint, got {q_min.tolist()} and {q_max.tolist()}")
    return -lambda_4 * (q - 0.5 * (q_min + q_max))

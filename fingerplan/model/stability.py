r"""Grasp stability with point contacts with friction: contact forces (osqp) and force closure.

Each contact ``i`` at :math:`p_i` with inward unit normal :math:`n_i` and friction
coefficient :math:`\mu` transmits forces in the cone :math:`\|f_t\| \le \mu f_n`,
linearised by ``m`` generators on its boundary,

.. math:: d_{ij} = \frac{n_i + \mu (\cos\theta_j\, t_1 + \sin\theta_j\, t_2)}{\sqrt{1 + \mu^2}},
   \quad \theta_j = 2\pi j / m,

(an inscribed pyramid: every force it admits is in the true cone), with :math:`t_1` the
surface tangent along ``u`` when it is given. A force is :math:`f_i = \sum_j \lambda_{ij}
d_{ij}`, :math:`\lambda \ge 0`, and the grasp matrix ``G`` maps :math:`\lambda` to the
wrench :math:`\sum_i (f_i, (p_i - c) \times f_i)` about the reference point ``c``.

* :class:`ContactForceQP` finds the least-effort forces that balance an external wrench
  :math:`w` (the object's weight, say), :math:`\min \|\lambda\|^2` s.t.
  :math:`G\lambda = -w`, :math:`\lambda \ge 0`, with osqp. The problem is set up once
  per number of contacts and only its data are updated along a plan.
* :func:`force_closure_margin` is the largest :math:`\varepsilon` with
  :math:`G\lambda = 0`, :math:`\sum \lambda = 1`, :math:`\lambda \ge \varepsilon`: an
  internal force that stays that far inside every cone (a linear program, solved with
  scipy's HiGHS). The grasp is in force closure when the margin is positive and ``G``
  has rank 6. Normalised by the number of generators, 1 is the best possible.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from scipy.optimize import linprog

from fingerplan._validation import FloatArray, as_finite, as_matrix, as_positive_int, as_vector
from fingerplan.errors import DomainError, InvalidInputError

__all__ = [
    "ContactForceQP",
    "ContactForces",
    "StabilitySpec",
    "cone_generators",
    "force_closure_margin",
    "grasp_matrix",
    "shared_qp",
]


@dataclass(frozen=True)
class StabilitySpec:
    """What a grasp must hold: friction, cone facets and the object's weight.

    Attributes:
        mu: Friction coefficient.
        facets: Generators per linearised cone.
        mass: Object mass [kg].
        gravity: Gravity vector in the palm frame [m/s^2].
    """

    mu: float = 0.5
    facets: int = 8
    mass: float = 1.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)

    def __post_init__(self) -> None:
        _check_mu(self.mu)
        as_positive_int("facets", self.facets, 3)
        if not np.isfinite(self.mass) or self.mass < 0:
            raise DomainError(f"mass must be finite and >= 0, got {self.mass!r}", self.mass)
        as_vector("gravity", self.gravity, 3)

    def weight(self) -> FloatArray:
        """The external wrench of the weight about the object's origin (its centre of mass)."""
        return np.concatenate([self.mass * np.asarray(self.gravity, dtype=float), np.zeros(3)])


def _check_mu(mu: Any) -> float:
    m = as_finite("friction coefficient", mu)
    if m < 0.0:
        raise DomainError(f"the friction coefficient must be >= 0, got {m!r}", mu)
    return m


def _frames(normals: FloatArray, tangents: FloatArray | None) -> tuple[FloatArray, FloatArray, FloatArray]:
    n = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    if tangents is None:
        ref = np.where(np.abs(n[:, [2]]) < 0.9, np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]]))
        t1 = ref - np.sum(ref * n, axis=1, keepdims=True) * n
    else:
        t1 = tangents - np.sum(tangents * n, axis=1, keepdims=True) * n
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    return n, t1, t2


def cone_generators(normals: Any, mu: float, facets: int = 8, tangents: Any | None = None) -> FloatArray:
    """Unit generators of the linearised cones, shape ``(k, m, 3)`` (see the module documentation)."""
    nrm = as_matrix("normals", normals, (None, 3))
    mu = _check_mu(mu)
    m = as_positive_int("facets", facets, 3)
    tan = None if tangents is None else as_matrix("tangents", tangents, (nrm.shape[0], 3))
    n, t1, t2 = _frames(nrm, tan)
    th = 2.0 * np.pi * np.arange(m) / m
    d = n[:, None, :] + mu * (np.cos(th)[None, :, None] * t1[:, None, :] + np.sin(th)[None, :, None] * t2[:, None, :])
    return d / np.sqrt(1.0 + mu * mu)


def grasp_matrix(points: Any, generators: Any, center: Any | None = None) -> FloatArray:
    """The ``6 x (k m)`` matrix from generator weights to the wrench (force, torque about ``center``)."""
    p = as_matrix("points", points, (None, 3))
    d = np.asarray(generators, dtype=float)
    if d.ndim != 3 or d.shape[0] != p.shape[0] or d.shape[2] != 3:
        raise InvalidInputError(f"generators must be (k, m, 3) for {p.shape[0]} contacts, got {d.shape}", d)
    c = np.zeros(3) if center is None else as_vector("center", center, 3)
    cols = []
    for i in range(p.shape[0]):
        for j in range(d.shape[1]):
            cols.append(np.concatenate([d[i, j], np.cross(p[i] - c, d[i, j])]))
    return np.array(cols).T


def _check_contacts(points: Any, normals: Any) -> tuple[FloatArray, FloatArray]:
    p = as_matrix("points", points, (None, 3))
    n = as_matrix("normals", normals, (p.shape[0], 3))
    if p.shape[0] < 3:
        raise InvalidInputError(f"a grasp needs at least three contacts, got {p.shape[0]}", p.shape[0])
    if np.any(np.linalg.norm(n, axis=1) < 1e-12):
        raise DomainError("contact normals must be nonzero", n)
    return p, n


@dataclass(frozen=True)
class ContactForces:
    r"""The result of :meth:`ContactForceQP.solve`.

    Attributes:
        feasible: True when the contacts can balance the wrench.
        forces: Contact forces [N], ``(k, 3)`` (NaN when infeasible).
        weights: Generator weights :math:`\lambda`, ``(k, m)``.
        residual: :math:`\|G\lambda + w\|` [N, N m].
        status: osqp's status text.
    """

    feasible: bool
    forces: FloatArray
    weights: FloatArray
    residual: float
    status: str

    @property
    def effort(self) -> float:
        r""":math:`\|f\|` over all contacts [N]."""
        return float(np.linalg.norm(self.forces))


class ContactForceQP:
    r"""Least-effort contact forces that balance a wrench, with osqp (set up once, updated per call).

    Args:
        num_contacts: Number of contacts ``k`` (>= 3).
        mu: Friction coefficient (>= 0).
        facets: Generators per cone ``m`` (>= 3).
        tolerance: osqp's absolute and relative tolerance.
    """

    def __init__(self, num_contacts: int, mu: float, facets: int = 8, tolerance: float = 1e-10) -> None:
        self.num_contacts = as_positive_int("num_contacts", num_contacts, 3)
        self.mu = _check_mu(mu)
        self.facets = as_positive_int("facets", facets, 3)
        nv = self.num_contacts * self.facets
        self._nv = nv
        P = sp.identity(nv, format="csc")
        # A = [G (dense pattern); I]: the pattern never changes, only the values of G.
        pattern = sp.vstack([sp.csc_matrix(np.ones((6, nv))), sp.identity(nv)], format="csc")
        self._A = pattern
        lo = np.concatenate([np.zeros(6), np.zeros(nv)])
        hi = np.concatenate([np.zeros(6), np.full(nv, np.inf)])
        self._solver = osqp.OSQP()
        self._solver.setup(
            P,
            np.zeros(nv),
            pattern,
            lo,
            hi,
            verbose=False,
            eps_abs=tolerance,
            eps_rel=tolerance,
            eps_prim_inf=1e-9,
            eps_dual_inf=1e-9,
            polishing=True,
            max_iter=20000,
        )

    def solve(
        self,
        points: Any,
        normals: Any,
        wrench: Any,
        center: Any | None = None,
        tangents: Any | None = None,
    ) -> ContactForces:
        """Balance the external ``wrench`` (force, torque about ``center``) with the contacts.

        Args:
            points: Contact points [m], ``(k, 3)``.
            normals: Inward normals (pointing into the object), ``(k, 3)``.
            wrench: The external wrench on the object, shape ``(6,)``.
            center: Reference point of the torques [m] (default the origin).
            tangents: Optional first tangent of each cone (e.g. the surface's ``c_u``).

        Raises:
            InvalidInputError: fewer than three contacts, or not ``num_contacts``.
            ShapeError: a wrench that is not a 6-vector.
        """
        p, n = _check_contacts(points, normals)
        if p.shape[0] != self.num_contacts:
            raise InvalidInputError(f"this QP was set up for {self.num_contacts} contacts, got {p.shape[0]}", p)
        w = as_vector("wrench", wrench, 6)
        d = cone_generators(n, self.mu, self.facets, tangents)
        g = grasp_matrix(p, d, center)
        # Column-major values of the dense block followed by the identity's ones.
        values = np.concatenate([np.concatenate([g[:, k], [1.0]]) for k in range(self._nv)])
        self._solver.update(
            Ax=values, l=np.concatenate([-w, np.zeros(self._nv)]), u=np.concatenate([-w, np.full(self._nv, np.inf)])
        )
        res = self._solver.solve(raise_error=False)
        status = str(res.info.status)
        solved = res.info.status_val in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        lam = np.maximum(np.asarray(res.x, dtype=float), 0.0) if solved and res.x is not None else None
        if (
            lam is None
            or not np.all(np.isfinite(lam))
            or float(np.linalg.norm(g @ lam + w)) > 1e-6 * max(1.0, float(np.linalg.norm(w)))
        ):
            # osqp stopped short (ill-conditioned grasps near the friction limit): decide
            # feasibility exactly with a linear program instead (HiGHS, min sum of weights).
            lp = linprog(np.ones(self._nv), A_eq=g, b_eq=-w, bounds=[(0, None)] * self._nv, method="highs")
            if lp.status != 0:
                nan = np.full((self.num_contacts, 3), np.nan)
                return ContactForces(False, nan, np.full((self.num_contacts, self.facets), np.nan), np.inf, status)
            lam = np.maximum(np.asarray(lp.x, dtype=float), 0.0)
            status = f"{status}; HiGHS LP feasible"
        residual = float(np.linalg.norm(g @ lam + w))
        weights = lam.reshape(self.num_contacts, self.facets)
        forces = np.einsum("km,kmi->ki", weights, d)
        return ContactForces(residual <= 1e-6 * max(1.0, float(np.linalg.norm(w))), forces, weights, residual, status)


@lru_cache(maxsize=32)
def shared_qp(num_contacts: int, mu: float, facets: int = 8) -> ContactForceQP:
    """One :class:`ContactForceQP` per ``(num_contacts, mu, facets)``, set up once and reused.

    Every :meth:`ContactForceQP.solve` replaces all of the problem's data, so callers can
    share an instance (not across threads).
    """
    return ContactForceQP(num_contacts, mu, facets)


def force_closure_margin(
    points: Any,
    normals: Any,
    mu: float,
    facets: int = 8,
    center: Any | None = None,
    tangents: Any | None = None,
) -> float:
    r"""The force-closure margin (see the module documentation); <= 0 when not in force closure.

    Returns :math:`k m\, \varepsilon^*`: 1 for the most balanced internal force, 0 on the
    boundary, and -1 when no internal force lies in the cones or ``G`` does not have rank
    6 (the contacts cannot resist every wrench whatever the forces).
    """
    p, n = _check_contacts(points, normals)
    mu = _check_mu(mu)
    d = cone_generators(n, mu, facets, tangents)
    g = grasp_matrix(p, d, center)
    if np.linalg.matrix_rank(g, tol=1e-9) < 6:
        return -1.0
    nv = g.shape[1]
    # Variables (lambda, eps): maximise eps, G lambda = 0, sum lambda = 1, lambda_j - eps >= 0.
    c = np.zeros(nv + 1)
    c[-1] = -1.0
    a_eq = np.zeros((7, nv + 1))
    a_eq[:6, :nv] = g
    a_eq[6, :nv] = 1.0
    b_eq = np.zeros(7)
    b_eq[6] = 1.0
    a_ub = np.hstack([-np.eye(nv), np.ones((nv, 1))])
    res = linprog(
        c, A_ub=a_ub, b_ub=np.zeros(nv), A_eq=a_eq, b_eq=b_eq, bounds=[(0, None)] * nv + [(None, None)], method="highs"
    )
    if res.status != 0:
        return -1.0
    return float(res.x[-1] * nv)

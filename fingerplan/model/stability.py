r"""Point contacts with friction: friction cones, the grasp matrix and least-effort contact forces (daqp).

Each contact ``i`` at $p_i$ with inward unit normal $n_i$ and friction
coefficient $\mu$ transmits forces in the cone $\|f_t\| \le \mu f_n$,
linearised by ``m`` generators on its boundary,

$$
d_{ij} = \frac{n_i + \mu (\cos\theta_j\, t_1 + \sin\theta_j\, t_2)}{\sqrt{1 + \mu^2}},
\quad \theta_j = 2\pi j / m,
$$

(an inscribed pyramid: every force it admits is in the true cone), with $t_1$ the
surface tangent along ``u`` when it is given. A force is $f_i = \sum_j \lambda_{ij}
d_{ij}$, $\lambda \ge 0$, and the grasp matrix ``G`` maps $\lambda$ to the
wrench $\sum_i (f_i, (p_i - c) \times f_i)$ about the reference point ``c``.

`StabilitySpec` states what every grasp must do (hold the weight, resist a stated
disturbance, within force and joint-torque bounds: `TorqueBounds`);
[`fingerplan.model.closure`][fingerplan.model.closure] checks a grasp against it.
`ContactForceQP` finds the least-effort forces that balance a wrench within the bounds,
$\min \|\lambda\|^2$ s.t. $G\lambda = -w$, $\lambda \ge 0$, with daqp (a dense
active-set solver: exact, and the same for the same data).
"""

from __future__ import annotations

import ctypes
from dataclasses import asdict, dataclass, fields, replace
from functools import lru_cache
from typing import Any

import daqp
import highspy
import numpy as np
import scipy.sparse as sp

from fingerplan._validation import FloatArray, as_finite, as_matrix, as_positive_int, as_vector
from fingerplan.errors import DomainError, InvalidInputError

__all__ = [
    "ContactForceQP",
    "ContactForces",
    "StabilitySpec",
    "TorqueBounds",
    "cone_generators",
    "grasp_matrix",
    "shared_qp",
]


@dataclass(frozen=True)
class StabilitySpec:
    """What every grasp must do: hold the object's weight and resist a stated disturbance within bounds.

    Attributes:
        mu: Friction coefficient.
        facets: Generators per linearised cone.
        mass: Object mass [kg].
        gravity: Gravity vector in the palm frame [m/s^2].
        max_force: Largest force [N] a contact may transmit (default: 5 x the weight).
        disturbance_force: The disturbance force [N] the grasp must resist along every
            palm axis, on top of the weight (default: 0.1 x the weight).
        disturbance_torque: The disturbance torque [N m] it must resist about every palm
            axis (default: the disturbance force x the object's bounding radius, which
            `resolved()` fills in).
        require_closure: Require force closure (margin >= 1, see `check_grasp()`);
            False asks only that the weight be held.
    """

    mu: float = 0.5
    facets: int = 8
    mass: float = 1.0
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    max_force: float | None = None
    disturbance_force: float | None = None
    disturbance_torque: float | None = None
    require_closure: bool = True

    def __post_init__(self) -> None:
        _check_mu(self.mu)
        as_positive_int("facets", self.facets, 3)
        if as_finite("mass", self.mass) < 0:
            raise DomainError(f"mass must be finite and >= 0, got {self.mass!r}", self.mass)
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "gravity", tuple(float(g) for g in as_vector("gravity", self.gravity, 3)))
        if self.max_force is not None:
            try:
                bound = float(self.max_force)  # inf: no bound
            except (TypeError, ValueError) as exc:
                raise InvalidInputError(
                    f"max_force must be a number [N], got {self.max_force!r}", self.max_force
                ) from exc
            if not bound > 0:
                raise DomainError(f"max_force must be > 0 [N], got {self.max_force!r}", self.max_force)
            object.__setattr__(self, "max_force", bound)
        for name in ("disturbance_force", "disturbance_torque"):
            value = getattr(self, name)
            if value is not None:
                if as_finite(name, value) < 0:
                    raise DomainError(f"{name} must be finite and >= 0, got {value!r}", value)
                object.__setattr__(self, name, float(value))
        if not isinstance(self.require_closure, bool):
            raise InvalidInputError(f"require_closure must be True or False, got {self.require_closure!r}", None)

    @property
    def weight_norm(self) -> float:
        """The object's weight [N]."""
        return float(self.mass * np.linalg.norm(self.gravity))

    def weight(self) -> FloatArray:
        """The external wrench of the weight about the object's origin (its centre of mass)."""
        return np.concatenate([self.mass * np.asarray(self.gravity, dtype=float), np.zeros(3)])

    def resolved(self, radius: float) -> StabilitySpec:
        """This spec with its defaults filled in for an object of bounding ``radius`` [m].

        Raises:
            DomainError: force closure is required but the disturbance is zero (a
                weightless object with default disturbances): state one.
        """
        w = self.weight_norm
        force = self.disturbance_force if self.disturbance_force is not None else 0.1 * w
        torque = self.disturbance_torque if self.disturbance_torque is not None else force * float(radius)
        spec = replace(
            self,
            max_force=self.max_force if self.max_force is not None else (5.0 * w if w > 0 else np.inf),
            disturbance_force=float(force),
            disturbance_torque=float(torque),
        )
        if spec.require_closure and (force <= 0.0 or torque <= 0.0):
            raise DomainError(
                f"force closure needs a disturbance to resist, got {force!r} N and {torque!r} N m "
                "(state disturbance_force and disturbance_torque, or require_closure=False)",
                (force, torque),
            )
        return spec

    def to_dict(self) -> dict[str, Any]:
        """Plain data (`from_dict()` reads it back)."""
        out = asdict(self)
        out["gravity"] = list(self.gravity)
        return out

    @classmethod
    def from_dict(cls, data: Any) -> StabilitySpec:
        """The spec that `to_dict()` wrote.

        Raises:
            InvalidInputError: not such a dict, or a value of the wrong type.
        """
        if not isinstance(data, dict) or set(data) - {f.name for f in fields(cls)}:
            raise InvalidInputError(f"not a stability spec: {str(data)[:200]!r}", data)
        try:
            kw = dict(data)
            if "gravity" in kw:
                kw["gravity"] = tuple(float(g) for g in kw["gravity"])
            return cls(**kw)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"bad stability spec {data!r}: {exc}", data) from exc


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
    flat = d.reshape(-1, 3)
    arms = np.repeat(p - c, d.shape[1], axis=0)
    return np.vstack([flat.T, np.cross(arms, flat).T])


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
    r"""The result of `ContactForceQP.solve()`.

    Attributes:
        feasible: True when the contacts can balance the wrench.
        forces: Contact forces [N], ``(k, 3)`` (NaN when infeasible).
        weights: Generator weights $\lambda$, ``(k, m)``.
        residual: $\|G\lambda + w\|$ [N, N m].
        status: The QP solver's status text.
    """

    feasible: bool
    forces: FloatArray
    weights: FloatArray
    residual: float
    status: str

    @property
    def effort(self) -> float:
        r"""$\|f\|$ over all contacts [N]."""
        return float(np.linalg.norm(self.forces))


#: daqp's infinity: larger bounds are no bound.
_DAQP_INF = 1e30
_DAQP_STATUS = {
    1: "solved",
    2: "solved (soft)",
    -1: "primal infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration limit",
}


class ContactForceQP:
    r"""Least-effort contact forces that balance a wrench, with daqp (a dense active-set QP solver).

    $\min \|\lambda\|^2$ subject to $G\lambda = -w$, $\lambda \ge 0$, every
    contact's force at most ``max_force`` ($\sum_j \lambda_{ij} \le f_{max}$, which
    bounds $\|f_i\|$ since the generators are unit vectors) and, when torque maps are
    given, every joint torque $\tau = M_i f_i + b$ within its bounds. An active-set
    method solves this small dense problem exactly (no iteration tolerance) and the same
    way for the same data: the forces depend on the grasp alone.

    Args:
        num_contacts: Number of contacts ``k`` (>= 3).
        mu: Friction coefficient (>= 0).
        facets: Generators per cone ``m`` (>= 3).
        joints: Joints per contact for torque rows (empty: no torque bounds).
    """

    def __init__(self, num_contacts: int, mu: float, facets: int = 8, joints: tuple[int, ...] = ()) -> None:
        self.num_contacts = as_positive_int("num_contacts", num_contacts, 3)
        self.mu = _check_mu(mu)
        self.facets = as_positive_int("facets", facets, 3)
        self.joints = tuple(int(j) for j in joints)
        if self.joints and len(self.joints) != self.num_contacts:
            raise InvalidInputError(f"{len(self.joints)} joint counts for {self.num_contacts} contacts", joints)
        nv = self.num_contacts * self.facets
        self._nv = nv
        self._hessian = np.eye(nv)
        self._cost = np.zeros(nv)
        self._sense = np.zeros(6 + nv + self.num_contacts + sum(self.joints), dtype=ctypes.c_int)
        self._sense[:6] = 5  # the balance rows: equalities (daqp's active and immutable)

    def solve(
        self,
        points: Any,
        normals: Any,
        wrench: Any,
        center: Any | None = None,
        tangents: Any | None = None,
        max_force: float = np.inf,
        torques: TorqueBounds | None = None,
        min_force: float = 0.0,
    ) -> ContactForces:
        """Balance the external ``wrench`` (force, torque about ``center``) with the contacts.

        Args:
            points: Contact points [m], ``(k, 3)``.
            normals: Inward normals (pointing into the object), ``(k, 3)``.
            wrench: The external wrench on the object, shape ``(6,)``.
            center: Reference point of the torques [m] (default the origin).
            tangents: Optional first tangent of each cone (e.g. the surface's ``c_u``).
            max_force: Largest force per contact [N].
            torques: Joint torque maps and bounds (the QP must be set up with ``joints``).
            min_force: Smallest normal force [N] of every contact (a squeeze: every finger
                presses, not only those the least-effort balance needs).

        Raises:
            InvalidInputError: fewer than three contacts, or not ``num_contacts``; torque
                maps that do not match the set-up.
            ShapeError: a wrench that is not a 6-vector.
        """
        p, n = _check_contacts(points, normals)
        if p.shape[0] != self.num_contacts:
            raise InvalidInputError(f"this QP was set up for {self.num_contacts} contacts, got {p.shape[0]}", p)
        w = as_vector("wrench", wrench, 6)
        d = cone_generators(n, self.mu, self.facets, tangents)
        g = grasp_matrix(p, d, center)
        a, lo, hi = _bound_rows(d, max_force, torques, self.joints, min_force)
        full = np.vstack([g, a])
        upper = np.concatenate([-w, np.minimum(hi, _DAQP_INF)])
        lower = np.concatenate([-w, np.maximum(lo, -_DAQP_INF)])
        x, _, flag, _ = daqp.solve(self._hessian, self._cost, full, upper, lower, self._sense.copy())
        status = _DAQP_STATUS.get(int(flag), f"daqp exit flag {int(flag)}")
        lam = np.maximum(np.asarray(x, dtype=float), 0.0) if int(flag) in (1, 2) else None
        scale = max(1.0, float(np.linalg.norm(w)))
        if lam is None or not np.all(np.isfinite(lam)) or not _within(full, lam, w, lo, hi, scale):
            # daqp found none (or stopped short on an ill-conditioned grasp near the friction
            # limit): decide feasibility exactly with a linear program (HiGHS, min sum of weights).
            a_ub, b_ub = _inequalities(a, lo, hi, self._nv)
            x = _solve_lp(np.ones(self._nv), g, -w, a_ub, b_ub, np.full(self._nv, np.inf))
            if x is None:
                nan = np.full((self.num_contacts, 3), np.nan)
                return ContactForces(False, nan, np.full((self.num_contacts, self.facets), np.nan), np.inf, status)
            lam = np.maximum(x, 0.0)
            status = f"{status}; HiGHS LP feasible"
        residual = float(np.linalg.norm(g @ lam + w))
        weights = lam.reshape(self.num_contacts, self.facets)
        forces = np.einsum("km,kmi->ki", weights, d)
        return ContactForces(residual <= 1e-6 * scale, forces, weights, residual, status)


def _within(a: FloatArray, lam: FloatArray, w: FloatArray, lo: FloatArray, hi: FloatArray, scale: float) -> bool:
    """Does ``lam`` balance ``w`` and keep the bound rows (to 1e-6, relative)?"""
    if float(np.linalg.norm(a[:6] @ lam + w)) > 1e-6 * scale:
        return False
    rows = a[6:] @ lam
    slack = 1e-6 * (1.0 + np.abs(hi[np.isfinite(hi)]).max(initial=0.0))
    return bool(np.all(rows >= lo - slack) and np.all(rows <= hi + slack))


def _inequalities(a: FloatArray, lo: FloatArray, hi: FloatArray, nv: int) -> tuple[FloatArray, FloatArray]:
    """The bound rows after ``lambda >= 0`` as ``A x <= b`` for an LP (infinite bounds dropped)."""
    rows = np.vstack([a[nv:], -a[nv:]])
    rhs = np.concatenate([hi[nv:], -lo[nv:]])
    keep = np.isfinite(rhs)
    return rows[keep], rhs[keep]


@dataclass(frozen=True)
class TorqueBounds:
    r"""Joint torques of the contacts' fingers as affine maps of the contact forces.

    Finger ``i``'s joints carry $\tau_i = M_i f_i + b_i$: $M_i = J_{c,i}^T$
    (the transposed Jacobian of its contact point, ``(n_i, 3)``) and $b_i$ the
    torque that holds the finger's own weight; each must stay within ``+-effort_i``.

    Attributes:
        maps: ``M_i`` per contact.
        bias: ``b_i`` per contact [N m].
        effort: The joints' effort limits per contact [N m].
    """

    maps: tuple[FloatArray, ...]
    bias: tuple[FloatArray, ...]
    effort: tuple[FloatArray, ...]

    @classmethod
    def of_hand(cls, hand: Any, q: Any, fingers: Any, points: Any, gravity: Any = (0.0, 0.0, -9.81)) -> TorqueBounds:
        """The torque maps of a [`Hand`][fingerplan.model.hand.Hand]'s ``fingers`` touching at ``points``.

        Joints whose URDF effort limit is 0 (unspecified) are not bounded.
        """
        bias = hand.gravity_torques(q, gravity)
        maps, biases, efforts = [], [], []
        for f, point in zip(fingers, np.asarray(points, dtype=float)):
            finger = hand.finger(f)
            maps.append(hand.contact_jacobian(q, f, point).T)
            biases.append(bias[list(finger.q_indices)])
            efforts.append(np.where(finger.effort > 0, finger.effort, np.inf))
        return cls(tuple(maps), tuple(biases), tuple(efforts))

    @property
    def joints(self) -> tuple[int, ...]:
        """Joints per contact."""
        return tuple(m.shape[0] for m in self.maps)

    def torques(self, forces: FloatArray) -> tuple[FloatArray, ...]:
        """The joint torques [N m] that transmit ``forces`` ``(k, 3)``."""
        return tuple(m @ f + b for m, f, b in zip(self.maps, forces, self.bias))

    def ratio(self, forces: FloatArray) -> float:
        """The largest ``|tau| / effort`` over all joints."""
        return max(float(np.max(np.abs(t) / e)) for t, e in zip(self.torques(forces), self.effort))


def _bound_rows(
    d: FloatArray, max_force: float, torques: TorqueBounds | None, joints: tuple[int, ...], min_force: float = 0.0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    r"""Rows (after ``G``) of the bounds on one wrench's weights: ``lambda >= 0``, forces, torques.

    A contact's row $\sum_j \lambda_{ij}$ is at most ``max_force`` and at least
    ``min_force`` times $\sqrt{1 + \mu^2}$ (its normal force is that sum over
    $\sqrt{1 + \mu^2}$: a floor of ``min_force`` on the normal force).
    """
    k, m, _ = d.shape
    nv = k * m
    given = torques.joints if torques is not None else ()
    if given != joints:
        raise InvalidInputError(f"torque maps for joints {given}, the problem was set up for {joints}", given)
    blocks = [np.eye(nv), np.kron(np.eye(k), np.ones((1, m)))]
    # The generators' mean is n / sqrt(1 + mu^2): its norm is each generator's normal share.
    normal_share = np.linalg.norm(d.mean(axis=1), axis=1)
    lo = [np.zeros(nv), float(min_force) / normal_share]
    hi = [np.full(nv, np.inf), np.full(k, float(max_force))]
    if torques is not None:
        rows = np.zeros((sum(joints), nv))
        r = 0
        for i, mi in enumerate(torques.maps):
            rows[r : r + mi.shape[0], i * m : (i + 1) * m] = mi @ d[i].T
            r += mi.shape[0]
        blocks.append(rows)
        lo.append(-np.concatenate(torques.effort) - np.concatenate(torques.bias))
        hi.append(np.concatenate(torques.effort) - np.concatenate(torques.bias))
    return np.vstack(blocks), np.concatenate(lo), np.concatenate(hi)


@lru_cache(maxsize=64)
def shared_qp(num_contacts: int, mu: float, facets: int = 8, joints: tuple[int, ...] = ()) -> ContactForceQP:
    """One `ContactForceQP` per ``(num_contacts, mu, facets, joints)``, set up once and reused.

    Every `ContactForceQP.solve()` replaces all of the problem's data, so callers can
    share an instance (not across threads).
    """
    return ContactForceQP(num_contacts, mu, facets, joints)


def _solve_lp(
    cost: FloatArray, a_eq: Any, b_eq: FloatArray, a_ub: Any, b_ub: FloatArray, upper: FloatArray
) -> FloatArray | None:
    """``argmin cost x``, ``a_eq x = b_eq``, ``a_ub x <= b_ub``, ``0 <= x <= upper`` (HiGHS); None if infeasible."""
    model = _highs_model(
        cost,
        sp.vstack([sp.csr_matrix(a_eq), sp.csr_matrix(a_ub)]).tocsc(),
        np.concatenate([b_eq, np.full(len(b_ub), -highspy.kHighsInf)]),
        np.concatenate([b_eq, b_ub]),
        np.zeros(len(cost)),
        np.where(np.isfinite(upper), upper, highspy.kHighsInf),
    )
    model.run()
    if model.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return np.asarray(model.getSolution().col_value, dtype=float)


def _highs_model(
    cost: FloatArray,
    matrix: sp.csc_matrix,
    row_lower: FloatArray,
    row_upper: FloatArray,
    col_lower: FloatArray,
    col_upper: FloatArray,
) -> Any:
    """A HiGHS model: minimise ``cost x`` with ``row_lower <= matrix x <= row_upper`` and the column bounds."""
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = matrix.shape[1], matrix.shape[0]
    lp.col_cost_ = cost
    lp.col_lower_ = col_lower
    lp.col_upper_ = col_upper
    lp.row_lower_ = row_lower
    lp.row_upper_ = row_upper
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = matrix.indptr
    lp.a_matrix_.index_ = matrix.indices
    lp.a_matrix_.value_ = matrix.data
    # The bare solver class: highspy.Highs prints a banner on stdout when first made (and
    # sets up Python callbacks this does not need).
    model = highspy._Highs()  # type: ignore[attr-defined]  # highspy's stubs leave out the private _Highs class
    model.setOptionValue("output_flag", False)
    model.passModel(lp)
    return model

"""The exception hierarchy of fingerplan.

Every error the package raises on purpose derives from `FingerplanError`. Errors
about the caller's input also derive from `ValueError` so that generic code that
catches ``ValueError`` keeps working. Each error keeps the offending value as an
attribute and says, in its message, what was wrong with it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

__all__ = [
    "ClusterLostError",
    "ConvergenceError",
    "DimensionMismatchError",
    "DomainError",
    "FingerplanError",
    "GraspUnreachableError",
    "InvalidInputError",
    "JointLimitError",
    "ModelError",
    "NonCommutingError",
    "NonFiniteError",
    "NotControllableError",
    "OutOfReachError",
    "PathError",
    "PlanFileError",
    "PlanningError",
    "PlanningTimeoutError",
    "RankDeficientError",
    "ShapeError",
    "SingularConfigurationError",
    "TimeBudgetError",
    "TransformError",
    "UnreachableError",
    "UnsupportedShapeError",
    "VerificationError",
    "caused_by_interrupt",
]


class FingerplanError(Exception):
    """Root of every error raised by fingerplan."""


class InvalidInputError(FingerplanError, ValueError):
    """An argument has a value the function cannot work with.

    Attributes:
        value: The offending value, as it was passed.
    """

    def __init__(self, message: str, value: Any = None) -> None:
        super().__init__(message)
        self.value = value


class ShapeError(InvalidInputError):
    """An array has the wrong shape.

    Attributes:
        value: The offending array.
        expected: The shape that was expected.
    """

    def __init__(self, name: str, value: Any, expected: tuple[int, ...]) -> None:
        shape = getattr(value, "shape", None)
        super().__init__(f"{name} must have shape {expected}, got shape {shape}", value)
        self.expected = expected


class NonFiniteError(InvalidInputError):
    """An array or number holds NaN or infinity."""

    def __init__(self, name: str, value: Any) -> None:
        super().__init__(f"{name} must be finite, got {value!r}", value)


class DimensionMismatchError(InvalidInputError):
    """Objects that must share a dimension do not.

    Attributes:
        expected: The dimension required.
        got: The dimension found.
    """

    def __init__(self, message: str, value: Any, expected: int, got: int) -> None:
        super().__init__(f"{message}: expected dimension {expected}, got {got}", value)
        self.expected = expected
        self.got = got


class DomainError(InvalidInputError):
    """A value lies outside the domain where it is defined (e.g. T <= 0)."""


class PlanningError(FingerplanError):
    """A planner could not produce a plan that meets its contract."""


class RankDeficientError(PlanningError):
    """The (extended) vector fields do not span the space at a point.

    Attributes:
        rank: The rank found.
        dimension: The dimension the fields had to span.
        point: The point where the rank was evaluated.
    """

    def __init__(self, message: str, rank: int, dimension: int, point: Any) -> None:
        super().__init__(f"{message}: rank {rank} < {dimension} at x = {point!r}")
        self.rank = rank
        self.dimension = dimension
        self.point = point


class ConvergenceError(PlanningError):
    """An iterative method stopped before reaching its tolerance.

    Attributes:
        error: The last error reached.
        tolerance: The tolerance asked for.
        iterations: The number of iterations done.
    """

    def __init__(self, message: str, error: float, tolerance: float, iterations: int) -> None:
        super().__init__(f"{message}: error {error:.3g} > tolerance {tolerance:.3g} after {iterations} iterations")
        self.error = error
        self.tolerance = tolerance
        self.iterations = iterations


class ModelError(FingerplanError):
    """A model (a URDF, a stratified system) is malformed or lacks the expected structure."""


class NonCommutingError(ModelError):
    """Moving-off fields do not commute with moving-on fields, so strata cannot be switched.

    Goodwine's planner reorders flows across switches (thesis Proposition 1 and
    Corollary 1); that needs every such bracket to vanish.

    Attributes:
        pairs: The failing ``(stratum, moving-on field, moving-off field, bracket)`` tuples,
            the bracket as text.
    """

    def __init__(self, message: str, pairs: list[tuple[str, str, str, str]]) -> None:
        shown = "; ".join(f"[{off}, {on}] = {br} in {st}" for st, on, off, br in pairs[:4])
        more = f" (and {len(pairs) - 4} more)" if len(pairs) > 4 else ""
        super().__init__(f"{message}: {shown}{more}")
        self.pairs = pairs


class NotControllableError(RankDeficientError):
    """A stratified system fails the controllability test of Theorem 4 (or its BSS does not span)."""


class TimeBudgetError(PlanningError):
    """A prescribed time is too short for the flows a segment needs.

    Attributes:
        segment: Index of the segment.
        available: The time prescribed for it [s].
        required: The time its moving-off flows alone take [s].
    """

    def __init__(self, segment: int, available: float, required: float) -> None:
        super().__init__(
            f"segment {segment} is given {available:.6g} s but its moving-off flows alone take {required:.6g} s"
        )
        self.segment = segment
        self.available = available
        self.required = required


class PlanningTimeoutError(PlanningError):
    """A plan spent its time budget (``PlanningContext.time_budget``) before it was done.

    Attributes:
        budget: The budget [s].
        subsegment: The subsegment it had reached.
        stage: What it was doing (``"subsegments"``, ``"sampling"``, ``"transform"``,
            ``"verifying"``).
    """

    def __init__(self, budget: float, subsegment: int, stage: str = "subsegments") -> None:
        where = f"at subsegment {subsegment}" if stage == "subsegments" else f"while {stage} ({subsegment} subsegments)"
        super().__init__(
            f"the time budget of {budget:g} s is spent {where} (raise the time budget, or take a smaller task)"
        )
        self.budget = budget
        self.subsegment = subsegment
        self.stage = stage


class UnreachableError(PlanningError):
    """A fingertip target is outside the finger's reach.

    Attributes:
        finger: The finger index (1-based).
        target: The target point [m] in the palm frame.
        residual: The remaining position error of the best attempt [m].
    """

    def __init__(self, message: str, finger: int, target: object, residual: float) -> None:
        super().__init__(f"finger {finger}: {message} (target {target!r}, residual {residual:.3g} m)")
        self.finger = finger
        self.target = target
        self.residual = residual


class SingularConfigurationError(PlanningError):
    """A finger Jacobian is (near) singular where it must be inverted.

    Attributes:
        finger: The finger index (1-based).
        q: The finger's joint angles [rad].
        sigma_min: The smallest singular value of its 3x3 Jacobian.
    """

    def __init__(self, finger: int, q: object, sigma_min: float, threshold: float) -> None:
        super().__init__(
            f"finger {finger} is singular at q = {q!r}: smallest singular value {sigma_min:.3g} < {threshold:.3g}"
        )
        self.finger = finger
        self.q = q
        self.sigma_min = sigma_min


class JointLimitError(PlanningError):
    """A joint angle is outside its limits.

    Attributes:
        finger: The finger index (1-based).
        joint: The joint name.
        value: The angle [rad].
        lower: Lower limit [rad].
        upper: Upper limit [rad].
    """

    def __init__(self, finger: int, joint: str, value: float, lower: float, upper: float) -> None:
        super().__init__(f"finger {finger}: joint {joint} not within limits: {lower:.4f} <= {value:.4f} <= {upper:.4f}")
        self.finger = finger
        self.joint = joint
        self.value = value
        self.lower = lower
        self.upper = upper


class TransformError(PlanningError):
    """The fitted-to-joint transform failed at a sample of a plan.

    Attributes:
        finger: The finger index (1-based).
        subsegment: The subsegment of the plan (1-based).
        time: Time of the sample [s].
        reason: What went wrong (the underlying error's message).
    """

    def __init__(self, finger: int, subsegment: int, time: float, reason: str) -> None:
        super().__init__(f"finger {finger}, subsegment {subsegment}, t = {time:.4f} s: {reason}")
        self.finger = finger
        self.subsegment = subsegment
        self.time = time
        self.reason = reason


class VerificationError(PlanningError):
    """A plan failed the independent verifier.

    Attributes:
        failures: One message per failed check.
        report: The verifier's report.
    """

    def __init__(self, failures: list[str], report: object) -> None:
        shown = "; ".join(failures[:5]) + (f" (and {len(failures) - 5} more)" if len(failures) > 5 else "")
        super().__init__(f"the plan fails verification: {shown}")
        self.failures = failures
        self.report = report


class GraspUnreachableError(PlanningError):
    """No grasp under the contact rule at a subsegment end: a finger cannot reach its contact.

    Attributes:
        finger: The finger (1-based), or None when no single finger is to blame (the
            contact does not exist, or no combination of contacts holds the object).
        subsegment: The subsegment whose end pose it is (0: the initial pose).
        reason: The underlying error's message.
        explain: Where contact selection raised it, a call giving the record of every
            candidate tried and why each failed; otherwise None.
        at: The task's path parameter (0 to 1) of the pose where it failed, where the
            planner knows it; otherwise None.
    """

    def __init__(self, finger: int | None, subsegment: int, reason: str) -> None:
        who = f" for finger {finger}" if finger else ""
        where = "at the start (subsegment 0)" if subsegment == 0 else f"at the end of subsegment {subsegment}"
        super().__init__(f"no grasp{who} {where}: {reason}")
        self.finger = finger
        self.subsegment = subsegment
        self.reason = reason
        self.explain: Callable[[], dict[str, Any]] | None = None
        self.at: float | None = None


class OutOfReachError(GraspUnreachableError):
    """A task no contact choice can do: the object beyond a finger's reach, or against its base.

    Raised before any planning (`ManipulationSetup.check_bases_clear()`), with the finger,
    the distance and the limit.
    """


class PathError(InvalidInputError):
    """A fingertip path for a relocation is unusable (it misses its ends or hits the object).

    Attributes:
        finger: The finger (1-based).
        subsegment: The subsegment (1-based).
        reason: What is wrong with it.
    """

    def __init__(self, finger: int, subsegment: int, reason: str) -> None:
        super().__init__(f"finger {finger}'s path in subsegment {subsegment}: {reason}", reason)
        self.finger = finger
        self.subsegment = subsegment
        self.reason = reason


class UnsupportedShapeError(InvalidInputError):
    """An object the planners cannot model.

    A mesh that is not closed or not convex, or one that no smooth chart fits within the
    stated error.

    Attributes:
        measured: The offending figure (relative volume deficit, fit error [m]).
        limit: The limit it exceeds.
    """

    def __init__(self, message: str, measured: float, limit: float) -> None:
        super().__init__(message, measured)
        self.measured = measured
        self.limit = limit


class PlanFileError(InvalidInputError):
    """A plan file that fingerplan cannot trust.

    An unknown format or version, or a stored hand whose URDF does not match its hash (the
    file was changed after export).

    Attributes:
        path: The file.
        reason: What is wrong with it.
    """

    def __init__(self, path: str, reason: str) -> None:
        super().__init__(f"{path!r}: {reason}", path)
        self.path = path
        self.reason = reason


class ClusterLostError(FingerplanError):
    """A sweep's cluster failed under it (the scheduler lost, workers killed): the tasks it did not finish are named.

    Not a result of those tasks: their results are not written, so running the same sweep
    again (a resume) runs them.

    Attributes:
        unfinished: The names of the tasks without a result.
    """

    def __init__(self, message: str, unfinished: list[str]) -> None:
        super().__init__(message)
        self.unfinished = unfinished


def caused_by_interrupt(exc: BaseException) -> bool:
    """Is ``exc`` a Ctrl-C, or raised because of one?

    A compiled module whose import is interrupted (highspy's, for one) raises
    ``ImportError: initialization failed`` from the ``KeyboardInterrupt``.
    """
    seen: set[int] = set()
    chain: BaseException | None = exc
    while chain is not None and id(chain) not in seen:
        if isinstance(chain, KeyboardInterrupt):
            return True
        seen.add(id(chain))
        chain = chain.__cause__ or chain.__context__
    return False

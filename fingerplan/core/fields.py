r"""Vector fields on $\mathbb{R}^n$, symbolic for exact brackets, fast numerically.

A `VectorField` holds a sympy column of expressions in named state symbols. Lie
brackets are computed symbolically, so they are exact to any depth, and each field is
compiled once with `sympy.lambdify()` for numerical use. Constant fields are
recognised and take a fast path (their bracket with anything constant is zero, their flow
is a straight line).

The bracket convention is the thesis' (Appendix, and eq. 2.23):

$$
[f, g](x) = \frac{\partial g}{\partial x} f(x) - \frac{\partial f}{\partial x} g(x),
$$

for which the flow sequence $\Phi(-g, \varepsilon) \circ \Phi(-f, \varepsilon)
\circ \Phi(g, \varepsilon) \circ \Phi(f, \varepsilon)$ moves by
$\varepsilon^2 [f, g] + O(\varepsilon^3)$ (eq. 2.16).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from functools import cached_property
from typing import Any

import numpy as np
import sympy as sp

from fingerplan._validation import FloatArray, as_vector
from fingerplan.errors import DimensionMismatchError, InvalidInputError, NonFiniteError

__all__ = ["VectorField", "lie_bracket", "rank_at", "state_symbols"]


def state_symbols(n: int, prefix: str = "x") -> tuple[sp.Symbol, ...]:
    """Return the real symbols ``x1, ..., xn`` used as state coordinates."""
    if n < 1:
        raise InvalidInputError(f"state dimension must be >= 1, got {n!r}", n)
    return tuple(sp.symbols(f"{prefix}1:{n + 1}", real=True))


class VectorField:
    r"""A smooth vector field $g : \mathbb{R}^n \to \mathbb{R}^n$ given by expressions.

    Args:
        components: The ``n`` components, sympy expressions (or numbers, or strings that
            sympy parses) in ``symbols``.
        symbols: The ``n`` state symbols, in state order.
        name: A label used in flow sequences, plots and exports.

    Raises:
        DimensionMismatchError: ``components`` and ``symbols`` differ in length.
        InvalidInputError: a component uses a symbol that is not a state symbol, or a
            symbol is repeated.
    """

    __slots__ = ("__dict__", "_exprs", "_symbols", "name")

    def __init__(
        self,
        components: Sequence[Any] | sp.Matrix,
        symbols: Sequence[sp.Symbol],
        name: str = "g",
    ) -> None:
        syms = tuple(symbols)
        if len(set(syms)) != len(syms) or not all(isinstance(s, sp.Symbol) for s in syms):
            raise InvalidInputError(f"state symbols must be distinct sympy Symbols, got {syms!r}", syms)
        comps = list(components)
        if len(comps) != len(syms):
            raise DimensionMismatchError(
                f"vector field {name!r} has {len(comps)} components for {len(syms)} state symbols",
                components,
                expected=len(syms),
                got=len(comps),
            )
        exprs = []
        for c in comps:
            try:
                e = sp.sympify(c, locals={s.name: s for s in syms})
            except (sp.SympifyError, TypeError) as exc:
                raise InvalidInputError(f"cannot read component {c!r} of field {name!r}", c) from exc
            exprs.append(e)
        extra = set().union(*(e.free_symbols for e in exprs)) - set(syms)
        if extra:
            names = sorted(str(s) for s in extra)
            raise InvalidInputError(
                f"field {name!r} uses symbols {names} that are not state symbols {[str(s) for s in syms]}",
                names,
            )
        self._exprs: tuple[sp.Expr, ...] = tuple(exprs)
        self._symbols = syms
        self.name = name

    # -- construction -------------------------------------------------------------------
    @classmethod
    def constant(cls, vector: Sequence[float], symbols: Sequence[sp.Symbol], name: str = "e") -> VectorField:
        """Return the constant field equal to ``vector`` everywhere."""
        vec = as_vector("vector", vector, len(tuple(symbols)))
        return cls([sp.nsimplify(v) if float(v).is_integer() else sp.Float(v) for v in vec], symbols, name)

    # -- symbolic view ------------------------------------------------------------------
    @property
    def dim(self) -> int:
        """State dimension ``n``."""
        return len(self._symbols)

    @property
    def symbols(self) -> tuple[sp.Symbol, ...]:
        """The state symbols."""
        return self._symbols

    @property
    def expressions(self) -> tuple[sp.Expr, ...]:
        """The components as sympy expressions."""
        return self._exprs

    @cached_property
    def matrix(self) -> sp.Matrix:
        """The field as an ``n x 1`` sympy matrix."""
        return sp.Matrix(self._exprs)

    @cached_property
    def jacobian_matrix(self) -> sp.Matrix:
        """The symbolic Jacobian ``dg/dx`` (``n x n``)."""
        return self.matrix.jacobian(self._symbols)

    @cached_property
    def is_constant(self) -> bool:
        """True when no component depends on the state."""
        return all(not e.free_symbols for e in self._exprs)

    @cached_property
    def is_zero(self) -> bool:
        """True when every component simplifies to zero."""
        return all(_vanishes(e, self._symbols) for e in self._exprs)

    # -- numerical view -----------------------------------------------------------------
    @cached_property
    def _func(self) -> Callable[..., Any]:
        return sp.lambdify(self._symbols, list(self._exprs), modules="numpy", cse=True)

    @cached_property
    def _jac_func(self) -> Callable[..., Any]:
        return sp.lambdify(self._symbols, self.jacobian_matrix.tolist(), modules="numpy", cse=True)

    @cached_property
    def _constant_value(self) -> FloatArray:
        value = np.array([float(e) for e in self._exprs])
        value.setflags(write=False)
        return value

    def __call__(self, x: Any) -> FloatArray:
        """Evaluate the field at the state ``x`` (shape ``(n,)``)."""
        if self.is_constant:
            as_vector("x", x, self.dim)
            return self._constant_value.copy()
        xv = as_vector("x", x, self.dim)
        return self.evaluate_unchecked(xv)

    def evaluate_unchecked(self, x: FloatArray) -> FloatArray:
        """Evaluate at ``x`` without input checks (for inner loops of integrators)."""
        if self.is_constant:
            return self._constant_value.copy()
        out = np.array(self._func(*x), dtype=float)
        if not np.all(np.isfinite(out)):
            raise NonFiniteError(f"field {self.name!r} at x = {x.tolist()}", out)
        return out

    def jacobian(self, x: Any) -> FloatArray:
        """Evaluate ``dg/dx`` at ``x`` (shape ``(n, n)``)."""
        xv = as_vector("x", x, self.dim)
        if self.is_constant:
            return np.zeros((self.dim, self.dim))
        return np.array(self._jac_func(*xv), dtype=float).reshape(self.dim, self.dim)

    # -- algebra ------------------------------------------------------------------------
    def scaled(self, factor: float, name: str | None = None) -> VectorField:
        """Return ``factor * self``."""
        return VectorField([factor * e for e in self._exprs], self._symbols, name or f"{factor}*{self.name}")

    def __neg__(self) -> VectorField:
        return VectorField([-e for e in self._exprs], self._symbols, f"-{self.name}")

    def __add__(self, other: VectorField) -> VectorField:
        self._check_compatible(other)
        return VectorField(
            [a + b for a, b in zip(self._exprs, other._exprs)], self._symbols, f"{self.name}+{other.name}"
        )

    def _check_compatible(self, other: VectorField) -> None:
        if not isinstance(other, VectorField):
            raise InvalidInputError(f"expected a VectorField, got {other!r}", other)
        if other._symbols != self._symbols:
            raise DimensionMismatchError(
                f"fields {self.name!r} and {other.name!r} live on different state symbols",
                other,
                expected=self.dim,
                got=other.dim,
            )

    def equals(self, other: VectorField) -> bool:
        """True when both fields are symbolically equal (after simplification)."""
        self._check_compatible(other)
        return all(_vanishes(a - b, self._symbols) for a, b in zip(self._exprs, other._exprs))

    def __repr__(self) -> str:
        return f"VectorField({self.name!r}, {list(self._exprs)})"


def _vanishes(expr: sp.Expr, symbols: tuple[sp.Symbol, ...]) -> bool:
    """True when ``expr`` is identically zero (expansion for polynomials, else simplify)."""
    if expr == 0:
        return True
    if expr.is_polynomial(*symbols):
        return bool(sp.expand(expr) == 0)
    return bool(sp.simplify(expr) == 0)


def lie_bracket(f: VectorField, g: VectorField, name: str | None = None) -> VectorField:
    r"""Return the Lie bracket $[f, g] = (\partial g/\partial x) f - (\partial f/\partial x) g$.

    The result is exact (symbolic) and expanded, so a bracket that vanishes identically
    for polynomial fields becomes the zero field. Two constant fields commute, and the
    bracket is then zero without any differentiation.
    """
    f._check_compatible(g)
    label = name or f"[{f.name},{g.name}]"
    if f.is_constant and g.is_constant:
        return VectorField([0] * f.dim, f.symbols, label)
    expr = g.jacobian_matrix * f.matrix - f.jacobian_matrix * g.matrix
    return VectorField([sp.expand(e) for e in expr], f.symbols, label)


def rank_at(fields: Sequence[VectorField], x: Any, tol: float = 1e-9) -> int:
    """Rank of the fields' values at ``x`` (0 for no fields)."""
    if not fields:
        return 0
    xv = as_vector("x", x)
    return int(np.linalg.matrix_rank(np.column_stack([f(xv) for f in fields]), tol=tol))

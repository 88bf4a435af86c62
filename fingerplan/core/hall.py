r"""The P. Hall basis and the free nilpotent Lie algebra it spans.

`HallBasis` lists the P. Hall basis of the free Lie algebra on ``m`` generators up
to degree ``k`` in the order of the thesis' Definition A-16: by degree, and inside a degree
by the indices of the left and then the right factor. Each element is either a generator
or a bracket $[B_j, B_l]$ of two earlier elements with $B_j < B_l$ and, when
$B_l = [B_a, B_b]$, $B_a \le B_j$. The number of elements of each degree is
given by Witt's formula (`witt_dimension()`).

The same class computes in the free nilpotent Lie algebra of step ``k`` (and in its
group): elements are expanded as non-commutative polynomials in the generators
($[X, Y] = XY - YX$), truncated above degree ``k``, and written back in the Hall
basis by linear algebra on the words of each degree. This gives the structure constants
used by the exact forward P. Hall coordinates and the exact realisation of a group element
by flows of the generators ([`fingerplan.core.flows`][fingerplan.core.flows]).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from fingerplan._validation import FloatArray, as_positive_int
from fingerplan.errors import InvalidInputError

__all__ = ["HallBasis", "HallElement", "WordPolynomial", "witt_dimension"]

# A non-commutative polynomial: word (tuple of generator indices) -> coefficient.
WordPolynomial = dict[tuple[int, ...], float]


def _mobius(n: int) -> int:
    result, p, m = 1, 2, n
    while p * p <= m:
        if m % p == 0:
            m //= p
            if m % p == 0:
                return 0
            result = -result
        p += 1
    return -result if m > 1 else result


def witt_dimension(m: int, d: int) -> int:
    r"""Dimension of the degree-``d`` part of the free Lie algebra on ``m`` generators.

    Witt's formula: $\frac{1}{d} \sum_{e | d} \mu(e)\, m^{d/e}$.
    """
    m = as_positive_int("m", m)
    d = as_positive_int("d", d)
    total = sum(_mobius(e) * m ** (d // e) for e in range(1, d + 1) if d % e == 0)
    return total // d


@dataclass(frozen=True)
class HallElement:
    """One element of a P. Hall basis.

    Attributes:
        index: Position in the basis (0-based).
        degree: Number of generators in the bracket.
        generator: Generator index (0-based) for a degree-1 element, else None.
        left: Index of the left factor for a bracket, else None.
        right: Index of the right factor for a bracket, else None.
        label: Readable form such as ``[X1,[X1,X2]]`` (generators numbered from 1).
    """

    index: int
    degree: int
    generator: int | None
    left: int | None
    right: int | None
    label: str


def _poly_add(a: WordPolynomial, b: WordPolynomial, scale: float = 1.0) -> WordPolynomial:
    out = dict(a)
    for w, c in b.items():
        out[w] = out.get(w, 0.0) + scale * c
    return {w: c for w, c in out.items() if c != 0.0}


class HallBasis:
    """The P. Hall basis of the free Lie algebra on ``m`` generators up to degree ``k``.

    Args:
        num_generators: ``m >= 1``.
        degree: ``k >= 1``, the largest bracket degree (the nilpotency step).

    Raises:
        InvalidInputError: ``m`` or ``k`` is not a positive integer.
    """

    def __init__(self, num_generators: int, degree: int) -> None:
        self.num_generators = as_positive_int("num_generators", num_generators)
        self.degree = as_positive_int("degree", degree)
        elems: list[HallElement] = [HallElement(i, 1, i, None, None, f"X{i + 1}") for i in range(self.num_generators)]
        for d in range(2, self.degree + 1):
            new: list[HallElement] = []
            for bj in elems:
                for bl in elems:
                    if bj.degree + bl.degree != d or not bj.index < bl.index:
                        continue
                    if bl.left is not None and not elems[bl.left].index <= bj.index:
                        continue
                    new.append(
                        HallElement(len(elems) + len(new), d, None, bj.index, bl.index, f"[{bj.label},{bl.label}]")
                    )
            elems.extend(new)
        self.elements: tuple[HallElement, ...] = tuple(elems)

    def __len__(self) -> int:
        return len(self.elements)

    def __getitem__(self, i: int) -> HallElement:
        return self.elements[i]

    def labels(self) -> list[str]:
        """Readable labels of all elements in basis order."""
        return [e.label for e in self.elements]

    def of_degree(self, d: int) -> list[HallElement]:
        """The elements of degree ``d``."""
        return [e for e in self.elements if e.degree == d]

    def index_of(self, label: str) -> int:
        """Index of the element with the given label (spaces ignored)."""
        key = label.replace(" ", "")
        for e in self.elements:
            if e.label == key:
                return e.index
        raise InvalidInputError(f"{label!r} is not in the P. Hall basis {self.labels()}", label)

    # -- the free associative algebra, truncated at degree k ---------------------------
    def multiply(self, a: WordPolynomial, b: WordPolynomial) -> WordPolynomial:
        """Product of two word polynomials, truncated above degree ``k``."""
        out: WordPolynomial = {}
        for wa, ca in a.items():
            for wb, cb in b.items():
                if len(wa) + len(wb) <= self.degree:
                    w = wa + wb
                    out[w] = out.get(w, 0.0) + ca * cb
        return {w: c for w, c in out.items() if c != 0.0}

    def commutator(self, a: WordPolynomial, b: WordPolynomial) -> WordPolynomial:
        """``ab - ba``, truncated."""
        return _poly_add(self.multiply(a, b), self.multiply(b, a), -1.0)

    @cached_property
    def _expansions(self) -> tuple[WordPolynomial, ...]:
        out: list[WordPolynomial] = []
        for e in self.elements:
            if e.generator is not None:
                out.append({(e.generator,): 1.0})
            else:
                left, right = e.left, e.right
                if left is None or right is None:  # pragma: no cover - construction guarantees it
                    raise InvalidInputError("malformed Hall element", e)
                out.append(self.commutator(out[left], out[right]))
        return tuple(out)

    def expand(self, index: int) -> WordPolynomial:
        """The word polynomial of basis element ``index``."""
        return dict(self._expansions[index])

    @cached_property
    def _degree_solvers(self) -> dict[int, tuple[list[int], list[tuple[int, ...]], FloatArray, FloatArray]]:
        solvers = {}
        for d in range(1, self.degree + 1):
            idx = [e.index for e in self.of_degree(d)]
            words = list(itertools.product(range(self.num_generators), repeat=d))
            mat = np.array([[self._expansions[i].get(w, 0.0) for i in idx] for w in words])
            solvers[d] = (idx, words, mat, np.linalg.pinv(mat))
        return solvers

    def to_hall(self, poly: WordPolynomial, check: bool = True) -> FloatArray:
        """Coordinates of a Lie polynomial in the Hall basis (truncated at degree ``k``).

        Raises:
            InvalidInputError: with ``check``, the polynomial is not a Lie element (or has
                a constant term).
        """
        coords = np.zeros(len(self))
        if check and poly.get((), 0.0) != 0.0:
            raise InvalidInputError("a Lie element has no constant term", poly)
        for d, (idx, words, mat, pinv) in self._degree_solvers.items():
            rhs = np.array([poly.get(w, 0.0) for w in words])
            if not rhs.any():
                continue
            sol = pinv @ rhs
            if check:
                resid = np.max(np.abs(mat @ sol - rhs))
                if resid > 1e-9 * max(1.0, np.max(np.abs(rhs))):
                    raise InvalidInputError(f"degree-{d} part is not a Lie element (residual {resid:.3g})", poly)
            coords[idx] = sol
        return coords

    def from_hall(self, coords: FloatArray) -> WordPolynomial:
        """The word polynomial of ``sum_i coords[i] B_i``."""
        out: WordPolynomial = {}
        for i, c in enumerate(coords):
            if c != 0.0:
                out = _poly_add(out, self._expansions[i], float(c))
        return out

    @cached_property
    def structure_constants(self) -> FloatArray:
        """``C[a, :, b]`` = Hall coordinates of ``[B_a, B_b]`` (zero above degree ``k``)."""
        z = len(self)
        out = np.zeros((z, z, z))
        for a, b in itertools.product(range(z), repeat=2):
            if self.elements[a].degree + self.elements[b].degree <= self.degree:
                out[a, :, b] = self.to_hall(self.commutator(self._expansions[a], self._expansions[b]))
        return out

    def ad_matrix(self, a: int) -> FloatArray:
        r"""Matrix of $\\mathrm{ad}_{B_a}$ in Hall coordinates (nilpotent)."""
        return self.structure_constants[a]

    # -- the group ---------------------------------------------------------------------
    def exp(self, poly: WordPolynomial) -> WordPolynomial:
        """Truncated exponential of a polynomial without constant term."""
        out: WordPolynomial = {(): 1.0}
        term: WordPolynomial = {(): 1.0}
        for n in range(1, self.degree + 1):
            term = {w: c / n for w, c in self.multiply(term, poly).items()}
            if not term:
                break
            out = _poly_add(out, term)
        return out

    def log(self, group: WordPolynomial) -> WordPolynomial:
        """Truncated logarithm of a group element (a polynomial with constant term 1)."""
        x = _poly_add(group, {(): 1.0}, -1.0)
        out: WordPolynomial = {}
        power: WordPolynomial = {(): 1.0}
        for n in range(1, self.degree + 1):
            power = self.multiply(power, x)
            if not power:
                break
            out = _poly_add(out, power, (-1.0) ** (n + 1) / n)
        return out

    def exp_generator(self, generator: int, t: float) -> WordPolynomial:
        """``exp(t X_generator)`` in the truncated algebra."""
        return {(generator,) * n: t**n / math.factorial(n) for n in range(self.degree + 1)}

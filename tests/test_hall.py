"""The P. Hall basis: the order of Definition A-16, Witt's formula, free-algebra identities."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fingerplan.core.hall import HallBasis, witt_dimension
from fingerplan.errors import InvalidInputError


def test_definition_a16_two_generators_degree_4():
    assert HallBasis(2, 4).labels() == [
        "X1",
        "X2",
        "[X1,X2]",
        "[X1,[X1,X2]]",
        "[X2,[X1,X2]]",
        "[X1,[X1,[X1,X2]]]",
        "[X2,[X1,[X1,X2]]]",
        "[X2,[X2,[X1,X2]]]",
    ]


def test_example2_basis_eq_2_18():
    assert HallBasis(2, 4).labels()[:7][-1] == "[X2,[X1,[X1,X2]]]"


def test_witt_known_values():
    # Necklace counts: m = 2 gives 2, 1, 2, 3, 6, 9, 18; m = 3 gives 3, 3, 8, 18, 48.
    assert [witt_dimension(2, d) for d in range(1, 8)] == [2, 1, 2, 3, 6, 9, 18]
    assert [witt_dimension(3, d) for d in range(1, 6)] == [3, 3, 8, 18, 48]


@settings(max_examples=12, deadline=None)
@given(st.integers(1, 4), st.integers(1, 5))
def test_counts_per_degree_equal_witt(m, k):
    if m**k > 300:
        k = 3
    basis = HallBasis(m, k)
    assert [len(basis.of_degree(d)) for d in range(1, k + 1)] == [witt_dimension(m, d) for d in range(1, k + 1)]


def test_hall_elements_are_linearly_independent_words():
    basis = HallBasis(3, 4)
    for d in range(1, 5):
        idx = [e.index for e in basis.of_degree(d)]
        words = sorted({w for i in idx for w in basis.expand(i)})
        mat = np.array([[basis.expand(i).get(w, 0.0) for i in idx] for w in words])
        assert np.linalg.matrix_rank(mat) == len(idx)


def test_structure_constants_antisymmetric_and_jacobi():
    basis = HallBasis(2, 5)
    c = basis.structure_constants
    np.testing.assert_allclose(c, -np.transpose(c, (2, 1, 0)), atol=1e-12)
    z = len(basis)
    ad = [basis.ad_matrix(a) for a in range(z)]
    # ad is a Lie algebra homomorphism: ad_[a,b] = [ad_a, ad_b] (Jacobi identity), on the
    # part of the algebra where no truncation intervenes.
    for a in range(z):
        for b in range(z):
            if basis[a].degree + basis[b].degree > 2:
                continue
            ad_ab = sum(c[a, i, b] * ad[i] for i in range(z))
            comm = ad[a] @ ad[b] - ad[b] @ ad[a]
            np.testing.assert_allclose(ad_ab, comm, atol=1e-12)


def test_exp_log_round_trip():
    basis = HallBasis(2, 4)
    rng = np.random.default_rng(2)
    lie = basis.from_hall(rng.normal(size=len(basis)))
    back = basis.log(basis.exp(lie))
    coords = basis.to_hall(back)
    np.testing.assert_allclose(coords, basis.to_hall(lie), atol=1e-12)


def test_not_a_lie_element_is_refused():
    basis = HallBasis(2, 2)
    with pytest.raises(InvalidInputError, match="not a Lie element"):
        basis.to_hall({(0, 1): 1.0})
    with pytest.raises(InvalidInputError):
        HallBasis(0, 3)
    with pytest.raises(InvalidInputError):
        basis.index_of("[X2,X1]")

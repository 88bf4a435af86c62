"""Flows, CBH substitution and exact realisation in the free nilpotent group."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fingerplan.core.fields import VectorField, state_symbols
from fingerplan.core.flows import Flow, FlowSequence, bracket_word, flow_map, realize_group_element, word_to_group
from fingerplan.core.hall import HallBasis
from fingerplan.errors import DomainError, InvalidInputError, NonFiniteError
from fingerplan.systems import brockett_integrator, thesis_example3


def test_constant_flow_closed_form_and_nonconstant_integration():
    x = state_symbols(2)
    c = VectorField.constant([1.0, -2.0], x, "c")
    np.testing.assert_array_equal(flow_map(c, [0.5, 0.5], -0.25), [0.25, 1.0])
    rot = VectorField([-x[1], x[0]], x, "rot")
    np.testing.assert_allclose(flow_map(rot, [1.0, 0.0], np.pi / 3), [0.5, np.sqrt(3) / 2], atol=1e-11)


def test_cbh_word_eq_2_16_and_2_27():
    basis = HallBasis(2, 2)
    assert bracket_word(basis, 2, 2.0) == [
        (0, np.sqrt(2)),
        (1, np.sqrt(2)),
        (0, -np.sqrt(2)),
        (1, -np.sqrt(2)),
    ]
    # Negative time: [-X1, X2], the order the thesis prints in eq. (3.22).
    assert bracket_word(basis, 2, -1.0) == [(0, -1.0), (1, 1.0), (0, 1.0), (1, -1.0)]


def test_bracket_word_has_leading_term_t_b():
    basis = HallBasis(2, 4)
    for idx in range(len(basis)):
        d = basis[idx].degree
        for t in (0.7, -1.3):
            coords = basis.to_hall(basis.log(word_to_group(basis, bracket_word(basis, idx, t))))
            low = [e.index for e in basis.elements if e.degree <= d]
            expect = np.zeros(len(low))
            expect[low.index(idx)] = t
            np.testing.assert_allclose(coords[low], expect, atol=1e-12)


def test_realize_group_element_is_exact():
    basis = HallBasis(2, 4)
    rng = np.random.default_rng(5)
    target = basis.exp(basis.from_hall(rng.normal(size=len(basis))))
    word = realize_group_element(basis, target)
    got = word_to_group(basis, word)
    keys = set(got) | set(target)
    assert max(abs(got.get(w, 0.0) - target.get(w, 0.0)) for w in keys) < 1e-10


def test_cbh_on_nilpotent_system_moves_along_bracket():
    """Brockett integrator is nilpotent of step 2: the four-flow sequence is exact."""
    sys = brockett_integrator()
    seq = FlowSequence.from_word(bracket_word(HallBasis(2, 2), 2, 0.8), sys.fields)
    np.testing.assert_allclose(seq.simulate([0.1, 0.2, 0.3]), [0.1, 0.2, 1.1], atol=1e-12)


flow_specs = st.lists(
    st.tuples(st.integers(0, 1), st.floats(0.01, 0.6), st.floats(-4.0, 4.0).filter(lambda a: abs(a) > 0.05)),
    min_size=1,
    max_size=4,
)


@settings(max_examples=20, deadline=None)
@given(flow_specs, st.floats(0.1, 20.0))
def test_time_scaling_preserves_state_proposition_3(specs, T):
    fields = thesis_example3().fields
    seq = FlowSequence(tuple(Flow(fields[i], t, a) for i, t, a in specs))
    x0 = [0.1, -0.2, 0.3]
    scaled = seq.scaled_to(T)
    assert scaled.total_time == pytest.approx(T)
    assert [f.parameter for f in scaled] == pytest.approx([f.parameter for f in seq])
    np.testing.assert_allclose(scaled.simulate(x0), seq.simulate(x0), atol=1e-10)


def test_trajectory_ends_where_simulate_does():
    g1, g2 = thesis_example3().fields
    seq = FlowSequence((Flow.signed(g1, -0.4), Flow.signed(g2, 0.6)))
    t, xs = seq.trajectory([0.0, 0.0, 0.0], samples_per_flow=10)
    assert t[-1] == pytest.approx(1.0) and xs.shape == (21, 3)
    np.testing.assert_allclose(xs[-1], seq.simulate([0.0, 0.0, 0.0]), atol=1e-9)


def test_merged_adds_consecutive_parameters():
    g1, g2 = thesis_example3().fields
    seq = FlowSequence((Flow.signed(g1, 0.4), Flow.signed(g1, -0.1), Flow.signed(g2, 0.0), Flow.signed(g2, 1.0)))
    merged = seq.merged()
    assert [(f.field.name, f.parameter) for f in merged] == [("g1", pytest.approx(0.3)), ("g2", 1.0)]


def test_bad_flows():
    g1, _ = thesis_example3().fields
    with pytest.raises(DomainError):
        Flow(g1, -1.0)
    with pytest.raises(NonFiniteError):
        Flow(g1, 1.0, float("nan"))
    with pytest.raises(InvalidInputError):
        Flow("g1", 1.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidInputError):
        FlowSequence.from_word([(3, 1.0)], [g1])
    with pytest.raises(InvalidInputError):
        FlowSequence().scaled_to(1.0)

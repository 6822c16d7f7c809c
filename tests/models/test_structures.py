"""The closed-loop structures as types: one registry that says everything about a
structure, checked against the thesis's closed loops (SPEC §3) and against its own consumers."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from workbench.errors import ScenarioError
from workbench.models.scenario import builtin_scenarios, get_scenario
from workbench.models.structures import GAIN_SHAPES, STRUCTURES, get_structure


def test_registry_is_complete_and_consistent():
    assert list(STRUCTURES) == [f"S{i}" for i in range(1, 7)]  # SPEC §3 order
    for sid, st in STRUCTURES.items():
        assert st.id == sid and st.title and "§" in st.title
        assert set(st.gains.values()) <= set(GAIN_SHAPES)
        assert st.scale is None or st.scale in st.gains
        assert st.compensated == (st.scale is not None)
        assert set(st.default_gains) <= set(st.gains)
        if st.full_observer:
            assert st.observer_gain in st.gains and st.gains[st.observer_gain] == "mat_nm"
        assert st.observer_size(4) in (0, 1, 4)
    # only the SPR structure is designed by synthesis; only S6 merges F̂ into F
    assert [s.id for s in STRUCTURES.values() if s.designable] == ["S5"]
    assert [s.id for s in STRUCTURES.values() if s.merged] == ["S6"]


def test_unknown_structure_is_bad_input():
    with pytest.raises(ScenarioError, match="S9"):
        get_structure("S9")


SINGLE_CONTACT = [n for n in builtin_scenarios() if get_scenario(n).contacts == 1]  # p > 1: assemble_multi


@pytest.mark.parametrize("name", SINGLE_CONTACT)
def test_symbolic_loop_sizes_match_the_structure(name):
    sc = get_scenario(name)
    st = get_structure(sc.structure)
    A, B, C, E = (sp.Matrix(M) for M in (sc.plant.A, sc.plant.B, sc.plant.C, sc.plant.E))
    n, m = A.shape[0], C.shape[0]
    parts = st.symbolic(A, B, C, E)
    nz = n + st.observer_size(n)
    assert parts.A.shape == (nz, nz) and parts.b.shape == (nz, 1) and parts.c.shape == (1, nz)
    assert len(st.state_names(sc.plant.state_names)) == nz
    assert parts.merged == st.merged
    # the gain symbols have the registry's shapes (S4's observer parameters are scalars)
    for key, M in parts.gains.items():
        assert M.shape == st.gain_shape(key, n, m), key
    # no compensation → no compensation columns (d, g, h vanish)
    if not st.compensated:
        assert parts.d.is_zero_matrix and parts.g.is_zero_matrix and parts.h.is_zero_matrix


def test_s3_closed_loop_is_the_thesis_form():
    """S3 [4.7]–[4.11]: z = (x, x̂), A_cl = [[A, BN], [LC, A − LC + BN]], F̂ at w = E x̂."""
    A = sp.Matrix([[0, 1], [0, -sp.Symbol("a")]])
    B, C, E = sp.Matrix([0, 1]), sp.Matrix([[1, 0]]), sp.Matrix([[0, 1]])
    p = get_structure("S3").symbolic(A, B, C, E)
    N, L = p.gains["N"], p.gains["L"]
    assert p.A == sp.Matrix(sp.BlockMatrix([[A, B * N], [L * C, A - L * C + B * N]]))
    assert p.g == sp.Matrix([[0, 0, 0, 1]]) and p.d == p.b


def test_equilibria_aspects_are_registered_from_verify():
    import workbench.verify.equilibria.sets as E

    assert get_structure("S6").aspect("equilibria") is E.pd_compensation_set
    assert all(s.aspect("equilibria") is not None for s in STRUCTURES.values())
    assert get_structure("S1").aspect("no-such-aspect", 7) == 7


def test_controller_form_reproduces_the_closed_loop():
    """The sampled-data controller of every built-in structure, taken to T → 0, is the
    continuous closed loop assemble derives symbolically (two independent constructions)."""
    from workbench.verify.simulation.assemble import closed_loop
    from workbench.verify.simulation.sampled import continuous_equivalent, controller_form

    for name in SINGLE_CONTACT:
        res = get_scenario(name).resolve()
        loop = closed_loop(res)
        ce = continuous_equivalent(controller_form(res), res.plant)
        np.testing.assert_allclose(np.linalg.eigvals(ce["A"]).real.max(),
                                   np.linalg.eigvals(loop.A).real.max(), rtol=1e-9, atol=1e-9)

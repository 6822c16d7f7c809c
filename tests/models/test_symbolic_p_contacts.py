"""One closed-loop construction for p ≥ 1 friction contacts (SPEC §2, §3): the symbolic form
``Structure.symbolic(A, B, C, E, Bf, Ef)``, evaluated, is the numeric ``Structure.numeric_loop``
the p-contact simulation and ``lti.closed_loop_ss`` are built from, and its p = 1 case is the
1-contact symbolic form that ``assemble`` lambdifies."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from workbench.errors import ScenarioError
from workbench.models.structures import STRUCTURES, get_structure

MULTI = [s.id for s in STRUCTURES.values() if s.multi_contact]
SYMS = sp.symbols("a J f", positive=True, real=True)
VALUES = {"a": 1.7, "J": 0.35, "f": 2.3}


def _random_plant(rng: np.random.Generator, n: int, m: int, p: int):
    """A plant ẋ = A x − B_f F(E_f x) + B u with random rational entries, in which the parameter
    symbols a (a damping entry), J (an inertia dividing the input column) and f (scaling the
    first friction column) appear, so the forms are functions of plant parameters."""
    def rat(shape):
        return sp.Matrix(*shape, lambda i, j: sp.Rational(int(rng.integers(-9, 10)), int(rng.integers(1, 6))))

    a, J, f = SYMS
    A = rat((n, n))
    A[n - 1, n - 1] = -a
    B = rat((n, 1)) / J
    B[n - 1, 0] = 1 / J            # never the zero column
    C = rat((m, n))
    Bf = rat((n, p))
    Bf[:, 0] = f * B               # the first contact acts at the input port, scaled
    Ef = rat((p, n))
    return A, B, C, Bf, Ef


def _gain_values(st, rng, n, m, p):
    return {key: rng.normal(size=st.gain_shape(key, n, m, p)) for key in st.gains if key != st.scale}


def _evaluate(parts, gains):
    """The symbolic loop's matrices at the plant values VALUES and the numeric gains."""
    subs = {s: VALUES[s.name] for s in SYMS}
    for key, M in parts.gains.items():
        subs.update(zip(M, np.asarray(gains[key], float).ravel()))
    names = ("A", "b", "c", "d", "g", "h")
    fn = sp.lambdify(list(subs), [getattr(parts, k) for k in names], modules="numpy")
    return dict(zip(names, (np.asarray(x, float) for x in fn(*subs.values()))))


def _numeric(M):
    return np.array(M.subs({s: VALUES[s.name] for s in SYMS}).evalf(), dtype=float)


@pytest.mark.parametrize("sid", MULTI)
@pytest.mark.parametrize("p", [1, 2, 3])
def test_symbolic_p_contact_form_evaluated_is_the_numeric_loop(sid, p):
    rng = np.random.default_rng(100 * p + int(sid[1]))
    n, m = 4, 2
    st = get_structure(sid)
    A, B, C, Bf, Ef = _random_plant(rng, n, m, p)
    gains = _gain_values(st, rng, n, m, p)
    parts = st.symbolic(A, B, C, Ef[0, :], Bf, Ef)
    nz = n + st.observer_size(n)
    assert (parts.b.shape, parts.d.shape, parts.c.shape, parts.g.shape, parts.h.shape) == \
        ((nz, p), (nz, p), (p, nz), (p, nz), (p, nz))
    for key, M in parts.gains.items():          # the registry's shapes, k with p rows
        assert M.shape == st.gain_shape(key, n, m, p), key
    sym = _evaluate(parts, gains)
    num = st.numeric_loop(*(_numeric(M) for M in (A, B, C, Bf, Ef)), gains)
    pairs = [("A", "A"), ("b", "B"), ("c", "C")]
    if st.compensated:
        pairs += [("d", "D"), ("g", "G"), ("h", "H")]
    else:
        assert num.D is None and not any(sym[k].any() for k in "dgh")
    for s_key, n_key in pairs:
        ref = getattr(num, n_key)
        # relative 1e-12 of the matrix: the two evaluations differ by the order of a few sums of
        # products and by least squares / SVD pseudo-inverse against the cancelled closed forms of
        # (BᵀB)⁻¹BᵀB_f and B_f⁺B on well-conditioned random columns (rounding ~1e-15)
        err = np.max(np.abs(sym[s_key] - ref))
        assert err <= 1e-12 * max(np.max(np.abs(ref)), 1.0), (sid, p, s_key, err)


def _thesis_one_contact(sid, A, B, C, E, gains):
    """The 1-contact loops written out from SPEC §3 (independent of the builder): S1 [3.3], S2
    [3.10]–[3.12], S3 [4.7]–[4.11], S5 [6.10]–[6.13]; (A, b, c, d, g, h)."""
    n = A.shape[0]
    Z, z = sp.zeros(n, n), sp.zeros(n, 1)
    if sid == "S1":
        return A + B * gains["Ky"] * C, B, E, z, z.T, z.T
    N, L = gains["N"], gains["K" if sid == "S2" else "L"]
    Acl = sp.Matrix(sp.BlockMatrix([[A, B * N], [L * C, A + B * N - L * C]]))
    b, c = B.col_join(z), E.row_join(z.T)
    if sid == "S2":
        return Acl, b, c, b * 0, c * 0, c * 0
    if sid == "S3":
        return Acl, b, c, b, z.T.row_join(E), z.T.row_join(z.T)
    k = gains["k"]
    return Acl, b, c, b, (k * C).row_join(E - k * C), z.T.row_join(N)


@pytest.mark.parametrize("sid", MULTI)
def test_p1_case_is_the_one_contact_symbolic_form(sid):
    """B_f = B, E_f = E given explicitly goes through the general allocation Γ = (BᵀB)⁻¹BᵀB_f
    and B_f⁺BN; it must be the 1-contact form exactly (sympy's simplify of the difference is
    zero), and that form must be the thesis's."""
    rng = np.random.default_rng(7)
    st = get_structure(sid)
    A, B, C, _, Ef = _random_plant(rng, 4, 2, 1)
    E = Ef[0, :]
    general = st.symbolic(A, B, C, E, B, E)
    one = st.symbolic(A, B, C, E)
    assert list(general.gains) == list(one.gains) and general.merged is one.merged is False
    thesis = _thesis_one_contact(sid, A, B, C, E, one.gains)
    for i, name in enumerate(("A", "b", "c", "d", "g", "h")):
        assert sp.simplify(general[i] - one[i]).is_zero_matrix, name
        assert sp.simplify(one[i] - thesis[i]).is_zero_matrix, name


def test_one_contact_structures_refuse_p_contacts():
    A, B, C, Bf, Ef = _random_plant(np.random.default_rng(3), 2, 1, 2)
    for sid in ("S4", "S6"):
        with pytest.raises(ScenarioError, match=f"structure: {sid} has no p-contact form"):
            get_structure(sid).symbolic(A, B, C, Ef[0, :], Bf, Ef)


def test_stage_scenario_symbolic_loop_evaluates_to_the_simulated_loop():
    """The two-contact stage (S5): ``assemble.symbolic_closed_loop`` of the scenario, evaluated at
    its parameters and gains, is the p-contact ``ClosedLoop`` the simulator runs (relative
    1e-12, as above; the allocation Γ = [1, 0] is exact in both)."""
    import workbench as wb
    from workbench.verify.simulation.assemble import symbolic_closed_loop

    sc = wb.get_scenario("two-contact-stage-scenario")
    res = sc.resolve()
    loop = wb.closed_loop(res)
    sym = symbolic_closed_loop(sc)
    subs = {sp.Symbol(k, real=True): v for k, v in res.plant.params.items()}
    for key, M in sym.gain_symbols.items():
        subs.update(zip(M, np.asarray(res.gains[key], float).ravel()))
    for s_key, n_key in (("A", "A"), ("b", "B"), ("c", "C"), ("d", "D"), ("g", "G"), ("h", "H")):
        got = np.array(getattr(sym, s_key).xreplace(subs).evalf(), dtype=float)
        ref = np.asarray(getattr(loop, n_key))
        assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref)), s_key


_ONE_PORT = """
name = "arm-with-a-friction-port"
structure = "S3"
t_end = 1.0
[plant]
params = { J = 0.5, Fv = 0.1, Fc = 0.3, r = 0.5 }
A = [[0, 1], [0, "-Fv/J"]]
B = [0, "1/J"]
Bf = [0, "r/J"]
C = [[1, 0]]
E = [[0, 1]]
friction = { law = "coulomb", Fc = "Fc" }
[gains]
N = [-2.0, -1.0]
L = [[20.0], [100.0]]
[[initial]]
x0 = [0.1, 0.0]
xhat0 = [0.0, 0.0]
"""


def test_one_contact_plant_with_its_own_friction_port():
    """A 1-contact plant whose friction acts through B_f = r·B ≠ B: the lambdified 1-contact loop
    the simulator runs has the friction column [B_f; 0], the allocation Γ = r and the observer
    column BΓ − B_f = 0, and equals the numeric construction (relative 1e-12, as above)."""
    import tomllib

    import workbench as wb
    from workbench.models.scenario import parse_scenario

    res = parse_scenario(tomllib.loads(_ONE_PORT)).resolve()
    loop = wb.closed_loop(res)
    num = res.plant
    J, r = 0.5, 0.5
    assert np.allclose(loop.b, [0, r / J, 0, 0]) and np.allclose(loop.d, [0, r / J, 0, 0])
    M = get_structure("S3").numeric_loop(num.A, num.B, num.C, num.Bf, num.Ef, res.gains)
    for key in ("A", "B", "C", "D", "G", "H"):
        ref = getattr(M, key)
        assert np.max(np.abs(getattr(loop, key) - ref)) <= 1e-12 * max(np.max(np.abs(ref)), 1.0), key

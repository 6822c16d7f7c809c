"""Continuation of a family of cycles: the member continued, its stability and the test
functions leave the family's multipliers 1 out (SPEC §5: one multiplier is 1 for an autonomous
system; a family of cycles adds one per family dimension, which is not a bifurcation).

The reference is a Hopf normal form with a third state that does not move,

    ż₁ = μ z₁ − 2 z₂ − z₁ r²,  ż₂ = 2 z₁ + μ z₂ − z₂ r²,  ż₃ = 0,

which has a cycle r = √μ of period T = π at every z₃: a family of translates along e₃.  Its
Floquet multipliers are, in closed form, 1 (along f), 1 (along e₃, the family) and
exp(−2μ·T) (radial: r' = μ r − r³ linearised at r² = μ gives −2μ).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.verify.orbits.continuation import _on_branch, bifurcation_diagram
from workbench.verify.orbits.shooting import ODEFlow, shoot


def hopf_family(mu: float, odd: bool = True) -> ODEFlow:
    """The Hopf oscillator with a resting third state; ``odd=False`` adds a quadratic term that
    keeps the family (ż₃ = 0, translation along e₃) but breaks the symmetry z → −z."""
    q = 0.0 if odd else 0.2

    def f(z):
        r2 = z[0] ** 2 + z[1] ** 2
        return np.array([mu * z[0] - 2 * z[1] - z[0] * r2,
                         2 * z[0] + mu * z[1] - z[1] * r2 + q * (z[0] ** 2 - 0.5 * r2), 0.0])
    return ODEFlow(f, 3, odd=odd)


@pytest.fixture(scope="module", params=[True, False], ids=["odd", "not odd"])
def family_diagram(request):
    odd = request.param
    mu0 = 0.3
    orb = shoot(hopf_family(mu0, odd), [0.55, 0.0, 0.2], math.pi)
    assert not orb.isolated            # the search's family rule (shooting.family_directions)
    d = bifurcation_diagram(lambda mu: hopf_family(mu, odd), (0.1, 1.0), param_name="mu",
                            starts=[(mu0, orb)], quiet=True)
    return odd, orb, d


def test_a_family_member_is_continued_over_the_whole_range(family_diagram):
    # Before, the start failed: the full-period equations are singular along the family
    # ("singular corrector matrix"), so the diagram had no branch at all.
    odd, _, d = family_diagram
    assert len(d.branches) == 1, d.notes
    br = d.branches[0]
    assert br.param_span == pytest.approx((0.1, 1.0))
    assert all(why.startswith("parameter bound") for why in br.stop_reasons.values())
    assert br.meta["family"]["dimension"] == 1
    assert all(p.family_dimension == 1 for p in br.points)


def test_the_family_multipliers_do_not_decide_stability_or_bifurcations(family_diagram):
    # every member attracts (radial multiplier exp(−2μπ) < 1), so every point is stable and
    # nothing bifurcates in (0.1, 1); counting the family's multiplier 1 (numerically 1 ± 1e-6)
    # made the stability and the branch-point test function (∏(λ − 1)) flip at random
    odd, _, d = family_diagram
    assert all(p.stable for p in d.branches[0].points)
    assert d.bifurcations == []


def test_the_multipliers_along_the_branch_match_the_closed_form(family_diagram):
    odd, _, d = family_diagram
    for p in d.branches[0].points:
        w = np.sort(np.abs(p.multipliers))
        # radial multiplier exp(−2μT), T = π, exact for the odd form (1e-4: the monodromy's
        # integration error); the quadratic term of the other form changes it slightly
        # (measured: at most 0.43 % over the branch), hence 2 % there
        ref = math.exp(-2 * p.param * math.pi)
        assert w[0] == pytest.approx(ref, rel=1e-4 if odd else 2e-2)
        # the trivial and the family's multipliers: 1 within the monodromy's accuracy
        assert w[1:] == pytest.approx([1.0, 1.0], abs=1e-5)
        if odd:
            assert p.period == pytest.approx(math.pi, rel=1e-8)
            assert math.hypot(p.point[0], p.point[1]) == pytest.approx(math.sqrt(p.param), rel=1e-6)


def test_the_member_continued(family_diagram):
    # odd: the family is its own mirror image, and the branch is its symmetric member z₃ = 0
    # (half-period form, no mirror branch); otherwise the member found, z₃ = 0.2, is kept
    odd, _, d = family_diagram
    br = d.branches[0]
    z3 = [p.point[2] for p in br.points]
    if odd:
        assert br.kind == "symmetric"
        assert "symmetric member" in br.meta["family"]["member"]
        assert np.max(np.abs(z3)) < 1e-9
    else:
        assert br.kind == "periodic"
        assert np.max(np.abs(np.array(z3) - 0.2)) < 1e-9


def test_another_member_is_on_the_branch(family_diagram):
    # a search at another seed that reaches another member (z₃ = −0.35) must not start a second
    # branch of the same family
    odd, _, d = family_diagram
    other = shoot(hopf_family(0.6, odd), [0.8, 0.0, -0.35], math.pi)
    assert _on_branch(other, 0.6, d.branches[0])
    # a cycle of another size at the same z₃ is not
    if odd:
        assert not _on_branch(other, 0.45, d.branches[0])


def test_a_start_that_does_not_correct_fails_with_a_reason():
    # neither the symmetric member nor the member found can be corrected without Newton steps:
    # one ContinuationError that says so (each fallback is tried once)
    from workbench.errors import ContinuationError
    from workbench.verify.orbits.continuation import ContinuationSettings, continue_orbit

    orb = shoot(hopf_family(0.3), [0.55, 0.0, 0.2], math.pi)
    with pytest.raises(ContinuationError, match="could not correct the start orbit"):
        continue_orbit(hopf_family, orb, 0.3, (0.1, 1.0), param_name="mu",
                       settings=ContinuationSettings(max_newton=0))


def test_the_branch_amplitude_does_not_depend_on_the_member(family_diagram):
    # the member-independent size of shooting.family_amplitude: here the family moves z₃ only,
    # so the amplitude is max |z₁| = √μ (closed form) whichever member is continued; and a member
    # of a family along z₁ reports half the peak-to-peak of z₁
    odd, _, d = family_diagram
    for p in d.branches[0].points:
        if odd:
            # the maximum over the stored points of a period (the integrator's steps), which
            # misses the peak by O(h²): measured at most 8e-6 relative, hence 1e-4
            assert p.amplitude == pytest.approx(math.sqrt(p.param), rel=1e-4)
        assert p.amplitude == pytest.approx(float(p.max_abs[0]))
    from workbench.verify.orbits.shooting import family_amplitude

    assert family_amplitude(np.array([0.5, 0.1]), np.array([0.3, -0.1]), np.array([0.5, 0.1]),
                            np.array([[1.0], [0.0]])) == pytest.approx(0.1)

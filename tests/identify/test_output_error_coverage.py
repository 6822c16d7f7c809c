"""Coverage of the output-error intervals (``--method output-error``) on synthetic closed-loop data.

Twelve seeds (2–13) of the Coulomb record of tests/identify/synthetic.py (the axis in the cascade
loop at 1 kHz, 0.1 µm encoder, offset, AR(1) force disturbance σ = 0.3 N), each identified by
the default fit and refined by output error (20 simulations). Calibrated 95 % intervals put the
count of covering seeds at Binomial(12, 0.95): at least 10 of 12 with probability 0.98 per
parameter, which is what is asserted. Slow (≈ 20 s per seed: the refinement simulates the whole
record per residual and Jacobian column), so in the full tier.

Measured over these seeds: J 11/12, Fv 8/12, Fc 10/12, offset 8/12. The intervals are the
prewhitened Newey–West sandwich on the output Jacobian; their standard errors are 0.65–0.97 of the
spread of the estimates, and the estimates share the disturbance-driven errors of the inverse
model (correlation 0.96 for Fv) with a mean Fv error of +0.9 standard deviations, which no
covariance of the simulation error accounts for.
"""
from __future__ import annotations

import pytest

from workbench.models.friction import Coulomb
from tests.identify import synthetic as S

SEEDS = range(2, 14)
NAMES = ("J", "Fv", "Fc", "offset")


@pytest.mark.full
@pytest.mark.xfail(strict=True, reason="measured over seeds 2-13: J 11/12, Fv 8/12, Fc 10/12, offset 8/12 -- the "
                   "output-error intervals are too narrow and Fv is biased (+0.9 sd) by the closed-loop disturbance")
def test_output_error_intervals_cover_the_true_values():
    from workbench.identify import identify
    from workbench.identify.output_error import refine_output_error

    law = Coulomb(Fc=S.TRUE["Fc"])
    ref = S.reference()
    hits = dict.fromkeys(NAMES, 0)
    for seed in SEEDS:
        oe = refine_output_error(identify(S.record(law, seed, ref=ref), law="coulomb"), S.LOOP, max_nfev=20)
        for k in NAMES:
            p = oe.parameters[k]
            hits[k] += p.low <= S.TRUE[k] <= p.high
    print("output-error coverage", hits)
    assert all(v >= 10 for v in hits.values()), hits

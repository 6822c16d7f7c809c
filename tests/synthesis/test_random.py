"""Random observable plants with one contact (n = 2…6): a certificate that passes an
independent check, or a stated reason — never silent garbage."""
from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from workbench.synthesis import SynthesisError
from workbench.synthesis.kyp import synthesize_observer

from .conftest import independent_kyp, independent_spr


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(2, 6), m=st.integers(1, 2),
       kind=st.sampled_from(["generic", "collocated", "mechanical"]),
       objective=st.sampled_from(["feasible", "max-decay", "min-gain"]),
       lam=st.floats(-3.0, 0.0))
def test_random_plants_certify_or_explain(seed, n, m, kind, objective, lam):
    rng = np.random.default_rng(seed)
    if kind == "mechanical" and n % 2 == 0:
        # chain of masses: positions measured, friction on mass 0 (collocated with the input)
        q = n // 2
        K = np.diag(rng.uniform(1, 100, q))
        K = K + K.T
        Dm = np.diag(rng.uniform(0.01, 1.0, q))
        Minv = np.diag(1.0 / rng.uniform(0.01, 1.0, q))
        A = np.block([[np.zeros((q, q)), np.eye(q)], [-Minv @ K, -Minv @ Dm]])
        B = np.zeros((n, 1))
        B[q, 0] = Minv[0, 0]
        E = np.zeros((1, n))
        E[0, q] = 1.0
        C = np.zeros((m, n))
        C[0, 0] = 1.0
        if m == 2:
            C[1, q - 1] = 1.0
    else:
        A = rng.normal(size=(n, n))
        B = rng.normal(size=(n, 1))
        C = rng.normal(size=(m, n))
        E = B.T.copy() if kind == "collocated" else rng.normal(size=(1, n))
    try:
        d = synthesize_observer(A, B, C, E, lam, objective=objective, n_freq=800)
    except SynthesisError as exc:
        msg = str(exc)
        assert msg and "\n" not in msg
        assert exc.kind in ("structural", "infeasible", "certificate", "solver")
        if exc.kind in ("structural", "certificate"):
            assert exc.check is not None and exc.check.name in msg
        return
    hur, re, hf, hb = independent_spr(A, B, C, E, lam, d.L, d.k, n=1500)
    assert hur, "certified design with non-Hurwitz M"
    assert hb > 0 and hf > 0 and re > 0, f"certified design fails the independent SPR test: {re}, {hf}"
    lp, lq, res = independent_kyp(d.P, A, B, C, E, lam, d.L, d.k)
    assert lp > 0 and lq > 0
    assert res <= 1e-8 * np.linalg.norm(d.P) * np.linalg.norm(B)
    assert d.decay_rate > 0 and np.isfinite(d.certificate.alpha)

"""The SPR frequency test of the certificate (certificate.frequency_margin, SPEC §4): from
HESSENBERG_MIN_N states on, DH(jωI − M)⁻¹B_f is evaluated through the Hessenberg form of M; it
must give the numbers of the dense solve (np.linalg.solve per frequency, the small-n route)."""
from __future__ import annotations

import numpy as np
import pytest

from workbench.synthesis import certificate
from workbench.synthesis.certificate import _resolvent_hessenberg, frequency_margin


def _stable(rng, n, spread):
    M = rng.standard_normal((n, n))
    M -= (np.max(np.linalg.eigvals(M).real) + 0.05) * np.eye(n)
    d = np.logspace(-spread, spread, n)            # badly balanced states
    return M * d[None, :] / d[:, None]


@pytest.mark.parametrize("n,p,spread", [(16, 1, 0), (24, 2, 2), (40, 1, 3), (40, 3, 1)])
def test_hessenberg_resolvent_is_the_dense_solve(n, p, spread):
    rng = np.random.default_rng(n + p)
    M = _stable(rng, n, spread)
    B, DH = rng.standard_normal((n, p)), rng.standard_normal((p, n))
    w = np.logspace(-4, 4, 3001)
    Z = _resolvent_hessenberg(M, B, DH, w)
    ref = DH[None] @ np.linalg.solve(1j * w[:, None, None] * np.eye(n)[None] - M[None],
                                     np.broadcast_to(B.astype(complex), (w.size, n, p)))
    # both backward stable: they agree to rounding × the conditioning of jωI − M; 1e-9 of the
    # largest |Z| (≤ 1e-12 seen)
    assert np.max(np.abs(Z - ref)) <= 1e-9 * np.max(np.abs(ref))


@pytest.mark.parametrize("n,p", [(16, 1), (40, 1), (24, 2)])
def test_frequency_margin_is_the_same_either_way(monkeypatch, n, p):
    rng = np.random.default_rng(7 * n + p)
    M = _stable(rng, n, 1)
    B = rng.standard_normal((n, p))
    DH = B.T + 0.3 * rng.standard_normal((p, n))    # HB > 0-ish, not necessarily SPR
    fast = frequency_margin(M, B, DH, n_freq=1500)
    monkeypatch.setattr(certificate, "HESSENBERG_MIN_N", 10 ** 9)
    dense = frequency_margin(M, B, DH, n_freq=1500)
    for key in ("min", "at_zero", "high_freq"):
        assert fast[key] == pytest.approx(dense[key], rel=1e-8, abs=1e-12)

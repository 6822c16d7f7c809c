"""Plants and independent checkers for the synthesis tests.

Everything here is built from NumPy directly (SPEC §4, §6), not from workbench.models, so the
tests do not depend on the model layer. The independent checker re-derives the SPR property
of T(s) = H(sI − M)⁻¹B by a different route than the production code (transfer-function
polynomials via scipy.signal and a plain complex evaluation on a grid).
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.signal as sig

# ----------------------------------------------------------------------------- Table 6.1 arm
J61 = 0.026
FV61 = 0.079
LAM_PLUS = -(0.57 - 0.39) / 0.07 + (0.082 - 0.079)   # viscous difference kept in the + branch
LAM_MINUS = -(0.51 - 0.38) / 0.08
LAM61 = min(LAM_PLUS, LAM_MINUS)


def arm_matrices(J: float = J61, Fv: float = FV61):
    A = np.array([[0.0, 1.0], [0.0, -Fv / J]])
    B = np.array([[0.0], [1.0 / J]])
    C = np.array([[1.0, 0.0]])
    E = np.array([[0.0, 1.0]])
    return A, B, C, E


def two_mass(Jm=0.026, Jl=0.052, Ks=50.0, Dc=0.2, Dm=0.079, Dl=0.01):
    """Motor inertia Jm with friction and viscous Dm, shaft stiffness Ks / damping Dc, load
    inertia Jl with viscous Dl. x = [qm, ql, vm, vl] (SI units)."""
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-Ks / Jm, Ks / Jm, -(Dc + Dm) / Jm, Dc / Jm],
                  [Ks / Jl, -Ks / Jl, Dc / Jl, -(Dc + Dl) / Jl]], dtype=float)
    B = np.array([[0.0], [0.0], [1.0 / Jm], [0.0]])
    E = np.array([[0.0, 0.0, 1.0, 0.0]])
    return A, B, E


def two_contact():
    """Two masses on a spring, a frictional contact on each; both positions measured."""
    m1, m2, ks, c1, c2 = 1.0, 2.0, 50.0, 0.5, 0.5
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-ks / m1, ks / m1, -c1 / m1, 0], [ks / m2, -ks / m2, 0, -c2 / m2]], dtype=float)
    Bf = np.array([[0, 0], [0, 0], [1 / m1, 0], [0, 1 / m2]], dtype=float)
    Ef = np.array([[0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    C = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    B = Bf[:, :1].copy()  # actuator on mass 1
    return A, B, Bf, C, Ef, np.array([-2.0, -3.0])


# ----------------------------------------------------------------------------- fake model layer
class NoFiniteSectorBound(ValueError):
    """Stand-in for workbench.models.friction.NoFiniteSectorBound (a ValueError subclass)."""


class AsymStribeck:
    """Asymmetric exponential Stribeck law (δ = 1 slope: (Fs − Fc)/vs), duck-typed."""

    def __init__(self, p: dict[str, float]):
        self.p = p

    def sector_bound(self, include_viscous: bool = True) -> float:
        p = self.p
        if p.get("delta", 1.0) < 1.0:
            raise NoFiniteSectorBound(f"δ = {p['delta']} < 1: the Stribeck slope is unbounded at v = 0+")
        lp = -(p["Fs_p"] - p["Fc_p"]) / p["vs_p"] + (p["Fv_p"] - p["Fv"])
        lm = -(p["Fs_m"] - p["Fc_m"]) / p["vs_m"]
        return min(lp, lm)


class ArmPlant:
    """Duck-typed FrictionalPlant for the Table 6.1 arm."""

    name = "arm-table-6.1"
    state_names = ("q", "qdot")
    params = dict(J=0.026, Fv=0.079, Fs_p=0.57, Fc_p=0.39, vs_p=0.07, Fv_p=0.082,
                  Fs_m=0.51, Fc_m=0.38, vs_m=0.08, delta=1.0)

    def numeric(self, **overrides):
        unknown = set(overrides) - set(self.params)
        if unknown:
            raise KeyError(f"unknown parameter {sorted(unknown)[0]}")
        p = {**self.params, **overrides}
        A, B, C, E = arm_matrices(p["J"], p["Fv"])
        return SimpleNamespace(A=A, B=B, C=C, E=E, friction=AsymStribeck(p), params=p)


class FixedLaw:
    def __init__(self, lam: float):
        self.lam = lam

    def sector_bound(self, include_viscous: bool = True) -> float:
        return self.lam


class TwoContactPlant:
    name = "two-contact"
    state_names = ("q1", "q2", "v1", "v2")
    params = {"dummy": 1.0}

    def numeric(self, **overrides):
        A, B, Bf, C, Ef, lam = two_contact()
        return SimpleNamespace(A=A, B=B, C=C, E=Ef[:1], friction=FixedLaw(lam[0]), params=dict(self.params),
                               Bf=Bf, Ef=Ef, frictions=(FixedLaw(lam[0]), FixedLaw(lam[1])))


# ----------------------------------------------------------------------------- independent checks
def independent_spr(A, Bf, C, Ef, lam, L, K, D=None, n=4000):
    """Return (hurwitz, min_re_normalised, hf_limit) computed via scipy.signal polynomials.

    One contact: T = H(sI − M)⁻¹B from ss2tf, evaluated with polyval on a wide grid; the
    high-frequency limit is −H M B. p contacts: Hermitian part of D·Z(jω) by direct solves.
    """
    A = np.asarray(A, float)
    Bf = np.asarray(Bf, float).reshape(A.shape[0], -1)
    p = Bf.shape[1]
    lam = np.broadcast_to(np.asarray(lam, float).ravel(), (p,))
    H = np.asarray(Ef, float).reshape(p, -1) - np.asarray(K, float).reshape(p, -1) @ C
    M = A - np.asarray(L, float) @ C - Bf @ np.diag(np.minimum(lam, 0)) @ H
    ev = np.linalg.eigvals(M)
    hurwitz = bool(np.all(ev.real < 0))
    wc = max(np.max(np.abs(ev)), 1e-12)
    w = np.concatenate([[0.0], np.logspace(np.log10(wc) - 5, np.log10(wc) + 5, n)])
    Dv = np.ones(p) if D is None else np.asarray(D, float)
    DH = Dv[:, None] * H
    if p == 1:
        num, den = sig.ss2tf(M, Bf, DH, np.zeros((1, 1)))
        T = np.polyval(num[0], 1j * w) / np.polyval(den, 1j * w)
        re = T.real * (w ** 2 + wc ** 2)
        hb = float((DH @ Bf)[0, 0])
        hf = float(-(DH @ M @ Bf)[0, 0])
    else:
        re = np.empty(w.size)
        for i, wi in enumerate(w):
            Z = DH @ np.linalg.solve(1j * wi * np.eye(M.shape[0]) - M, Bf)
            re[i] = np.linalg.eigvalsh(0.5 * (Z + Z.conj().T))[0] * (wi ** 2 + wc ** 2)
        S = DH @ Bf
        hb = float(np.linalg.eigvalsh(0.5 * (S + S.T))[0])
        X = -(DH @ M @ Bf)
        hf = float(np.linalg.eigvalsh(0.5 * (X + X.T))[0])
    return hurwitz, float(np.min(re)) / (abs(hb) * wc), hf, hb


def independent_kyp(P, A, Bf, C, Ef, lam, L, K, D=None):
    """(λmin(P), λmin(Q), ‖BᵀP − DH‖) recomputed from scratch."""
    Bf = np.asarray(Bf, float).reshape(A.shape[0], -1)
    p = Bf.shape[1]
    lam = np.broadcast_to(np.asarray(lam, float).ravel(), (p,))
    H = np.asarray(Ef, float).reshape(p, -1) - np.asarray(K, float).reshape(p, -1) @ C
    M = A - L @ C - Bf @ np.diag(np.minimum(lam, 0)) @ H
    Q = -(P @ M + M.T @ P)
    Dv = np.ones(p) if D is None else np.asarray(D, float)
    return (float(np.linalg.eigvalsh(P)[0]), float(np.linalg.eigvalsh(0.5 * (Q + Q.T))[0]),
            float(np.linalg.norm(Bf.T @ P - Dv[:, None] * H)))


@pytest.fixture
def arm():
    return arm_matrices()


@pytest.fixture
def arm_plant():
    return ArmPlant()

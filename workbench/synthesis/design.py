"""Plant-level synthesis wrappers returning :class:`GainSet` (hand-written glue).

A *plant* is duck-typed: ``plant.numeric(**overrides)`` returns an object with NumPy
``A (n,n)``, ``B (n,1)``, ``C (m,n)``, ``E (1,n)``, ``friction`` (a law with
``sector_bound()``, raising a ``ValueError`` subclass such as ``NoFiniteSectorBound`` when
no finite λ exists), ``params`` (name → float) and optionally ``Bf (n,p)``, ``Ef (p,n)``,
``frictions`` (p laws) for p contacts. An object that already has these attributes (and no
``numeric``) is accepted too (no robust mode then).

Robust mode (``robust_pct``): every parameter in ``robust_params`` (default: all numeric
parameters except shape exponents whose name contains "delta"/"δ") varies by ±pct %; the
observer LMI is imposed at all 2^q vertices (de-duplicated, worst λ kept per distinct
(A, B)); the certificate is re-checked at every vertex, and at ``n_samples`` random interior
points of the box with the P-free checks (SPR frequency test, minimality, Hurwitz) — the
vertex LMIs do not imply the interior because A depends non-affinely on the parameters. The
controller is checked at every vertex and sample as well.
"""
from __future__ import annotations

import itertools
import time
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from .certificate import Certificate, frequency_margin, hurwitz_margin, verify_certificate
from .controller import ControllerDesign, check_controller, design_controller
from workbench.models.structures import S4, S5
from workbench.models.validate import check_plant

from .defaults import DEFAULT_OBJECTIVE, default_decay_rate
from .errors import SynthesisError
from .gainset import GainSet
from .plant_data import plant_arrays
from .kyp import ObserverDesign, certify_observer, synthesize_observer
from .reduced import design_reduced_order
from .time_limit import check_time

__all__ = ["synthesize", "synthesize_reduced_order", "certify_plant_gains", "box_vertices", "plant_arrays",
           "MAX_ROBUST_PARAMS", "DEFAULT_OBJECTIVE", "default_decay_rate"]

#: at most 2**MAX_ROBUST_PARAMS vertices.
MAX_ROBUST_PARAMS = 12


def _numeric(plant: Any, overrides: Mapping[str, float] | None, label: str = "nominal") -> Any:
    if hasattr(plant, "numeric"):
        try:
            return plant.numeric(**dict(overrides or {}))
        except SynthesisError:
            raise
        except (TypeError, KeyError, ValueError) as exc:
            raise SynthesisError(f"plant.numeric failed at {label}: {exc}", kind="input") from None
    if overrides:
        raise SynthesisError("params/robust mode need a plant with a numeric(**overrides) method", kind="input")
    return plant


def _numeric_each(plant: Any, overrides: Sequence[Mapping[str, float]], labels: Sequence[str],
                  doing: str) -> Iterator[Any]:
    """:func:`_numeric` at each of ``overrides`` (labelled ``labels``) in turn, through the
    plant's ``numeric_each`` where it has one (the matrices and laws built once per distinct
    value of their parameters); the time limit is checked before each plant (``doing``: what for)."""
    each = getattr(plant, "numeric_each", None)
    it = iter(each(overrides)) if callable(each) else None
    for i, (o, label) in enumerate(zip(overrides, labels)):
        check_time(doing, i, len(overrides))
        if it is None:
            yield _numeric(plant, o, label)
            continue
        try:
            num = next(it)
        except SynthesisError:
            raise
        except (TypeError, KeyError, ValueError) as exc:
            raise SynthesisError(f"plant.numeric failed at {label}: {exc}", kind="input") from None
        yield num


def static_excess_pairs(plant: Any) -> list[tuple[str, str]]:
    """``(Fs name, Fc name)`` of every friction branch of ``plant`` whose static and Coulomb
    levels are both plant parameters (the law requires Fs ≥ Fc)."""
    specs = [s for s in (tuple(getattr(plant, "frictions", ()) or ()) or (getattr(plant, "friction", None),))
             if s is not None and hasattr(s, "kind")]
    out: list[tuple[str, str]] = []
    while specs:
        s = specs.pop(0)
        if s.kind == "asymmetric":
            specs += [s.positive, s.negative]
            continue
        fs, fc = s.fields.get("Fs"), s.fields.get("Fc")
        if isinstance(fs, str) and isinstance(fc, str) and (fs, fc) not in out:
            out.append((fs, fc))
    return out


def perturbed(nominal: Mapping[str, float], names: Sequence[str], rel: Sequence[float],
              pairs: Sequence[tuple[str, str]] = ()) -> dict[str, float]:
    """``nominal[k]·(1 + r)`` for each name k and relative change r, except that a static level
    Fs paired with its Coulomb level Fc (``pairs``) moves through its excess over Fc:
    Fs' = Fc' + (Fs − Fc)·(1 + r). With |r| < 1 every point keeps the law's Fs ≥ Fc."""
    out = {k: float(nominal[k]) * (1.0 + r) for k, r in zip(names, rel)}
    for fs, fc in pairs:
        if fs in out:
            r = rel[list(names).index(fs)]
            fc_new = out.get(fc, float(nominal[fc]))
            out[fs] = fc_new + (float(nominal[fs]) - float(nominal[fc])) * (1.0 + r)
    return out


def box_vertices(nominal: Mapping[str, float], pct: float, names: Sequence[str] | None = None,
                 pairs: Sequence[tuple[str, str]] = ()) -> list[dict[str, float]]:
    """All 2^q corners of the box ``nominal[name]·(1 ± pct/100)`` for the given names.

    Default names: every finite non-zero numeric parameter whose name does not contain
    ``delta`` or ``δ`` (shape exponents: δ < 1 has no finite λ). A static level in ``pairs``
    (see ``static_excess_pairs``) is varied through its excess over the Coulomb level, so
    no corner has Fs < Fc (the law refuses it); see ``perturbed``.
    """
    if not (np.isfinite(pct) and 0 < pct < 100):
        raise SynthesisError(f"robust_pct: must lie in (0, 100), got {pct!r}", kind="input")
    if names is None:
        names = [k for k, v in nominal.items()
                 if isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) and v != 0
                 and "delta" not in k.lower() and "δ" not in k]
    else:
        missing = [k for k in names if k not in nominal]
        if missing:
            raise SynthesisError(f"robust_params: unknown parameter {missing[0]!r}", kind="input")
    names = list(names)
    if len(names) > MAX_ROBUST_PARAMS:
        raise SynthesisError(f"robust mode: {len(names)} uncertain parameters give 2^{len(names)} vertices; "
                             f"pass robust_params with at most {MAX_ROBUST_PARAMS} names", kind="input")
    f = pct / 100.0
    out = []
    pairs = [(fs, fc) for fs, fc in pairs if fs in nominal and fc in nominal]
    for signs in itertools.product((-1.0, 1.0), repeat=len(names)):
        out.append(perturbed(nominal, names, [s * f for s in signs], pairs))
    return out


def _controller(method: Any, opts: Mapping[str, Any] | None, A: np.ndarray, B: np.ndarray,
                vertices_AB: list[tuple[np.ndarray, np.ndarray]]) -> ControllerDesign:
    o = dict(opts or {})
    if isinstance(method, str) and method == "lmi":
        o.setdefault("vertices", vertices_AB)
    des = design_controller(A, B, method, **o)
    if vertices_AB:
        des = check_controller(A, B, des.N, vertices=vertices_AB, method=des.method, options=des.options)
    return des


def synthesize(plant: Any, *, objective: str = DEFAULT_OBJECTIVE, decay: float | None = None,
               robust_pct: float | None = None, robust_params: Sequence[str] | None = None,
               params: Mapping[str, float] | None = None, controller: Any = "lqr",
               controller_options: Mapping[str, Any] | None = None, k_bound: float | None = None,
               L_bound: float | None = None, solver: str = "CLARABEL", n_samples: int = 8, seed: int = 0,
               plant_name: str | None = None, n_freq: int = 1500) -> GainSet:
    """Certified S5 gains (N, L, k) for a plant (Thm 6.4.1–6.4.2, SPEC §4).

    Parameters
    ----------
    plant : object
        See the module docstring.
    objective, decay, k_bound, L_bound, solver
        As in :func:`workbench.synthesis.kyp.synthesize_observer` (decay in 1/s). Default:
        :data:`DEFAULT_OBJECTIVE` (``min-gain``) with, when ``decay`` is None, the decay of
        :func:`default_decay_rate` for the controller's N (the CLI's defaults).
    robust_pct : float, optional
        Half-width of the uncertainty box in percent of each nominal parameter.
    robust_params : sequence of str, optional
        Names of the uncertain parameters (default: see :func:`box_vertices`).
    params : mapping, optional
        Nominal parameter overrides passed to ``plant.numeric``.
    controller : {"lqr", "place", "lmi"} or array
        Controller method (N = −K of python-control) or an explicit N; options in
        ``controller_options`` (``Q``, ``R`` / ``poles`` / ``decay``, ``min_damping``, ``N_bound``).
        Default: LQR with Q = I, R = I (a bare plant has no controller of its own; a
        scenario's N is kept by ``workbench.pipeline.synthesize_gains``, or pass it here).
    n_samples, seed : int
        Robust mode: random interior points re-checked with the P-free certificate.
    plant_name : str, optional
        Identifier stored in the gain set.

    Returns
    -------
    GainSet
        ``structure="S5"``; ``certificate`` holds the observer checks (each with its margin),
        the controller checks, and in robust mode the per-vertex and sample summaries.

    Raises
    ------
    SynthesisError
        With a one-line reason (``.to_dict()`` gives the JSON error object).
    """
    t0 = time.perf_counter()
    check_plant(plant)
    num = _numeric(plant, params)
    nom = plant_arrays(num)
    A, B, C, Bf, Ef, lam, p = nom["A"], nom["B"], nom["C"], nom["Bf"], nom["Ef"], nom["lam"], nom["p"]
    vertices = None
    vert_AB: list[tuple[np.ndarray, np.ndarray]] = []
    samples: list[dict[str, Any]] = []
    vparams: list[dict[str, float]] = []
    names_used: list[str] = []
    if robust_pct is not None:
        base = {**nom["params"], **dict(params or {})}
        pairs = static_excess_pairs(plant)
        vparams = box_vertices(base, float(robust_pct), robust_params, pairs)
        names_used = list(vparams[0].keys())
        vertices = []
        labels = ["vertex " + ", ".join(f"{k}={v:.4g}" for k, v in vp.items()) for vp in vparams]
        built = _numeric_each(plant, [{**dict(params or {}), **vp} for vp in vparams], labels,
                              "building the robust box's vertices")
        for label, vnum in zip(labels, built):
            vn = plant_arrays(vnum, label)
            vertices.append({"A": vn["A"], "B": vn["Bf"], "lam": vn["lam"], "C": vn["C"], "E": vn["Ef"],
                             "label": label})
            vert_AB.append((vn["A"], vn["B"]))
        rng = np.random.default_rng(seed)
        f = float(robust_pct) / 100.0
        for i in range(max(0, int(n_samples))):
            check_time("building the robust box's interior samples", i, int(n_samples))
            sp_ = perturbed(base, names_used, [f * rng.uniform(-1.0, 1.0) for _ in names_used],
                            [(fs, fc) for fs, fc in pairs if fs in base and fc in base])
            label = "sample " + ", ".join(f"{k}={v:.4g}" for k, v in sp_.items())
            sn = plant_arrays(_numeric(plant, {**dict(params or {}), **sp_}, label), label)
            samples.append({"label": label, **sn})
    design_ctrl = lambda: _controller(controller, controller_options, A, B,  # noqa: E731
                                      vert_AB + [(s["A"], s["B"]) for s in samples])
    ctrl = None
    decay_source = "given"
    if decay is None and objective == "min-gain":
        # min-gain's default decay needs N (certainty equivalence, Remark 6.4.1: N does not
        # depend on the observer); a given N is used as it is, so the observer's own refusals
        # (unobservable modes, no sector bound) still come first
        if isinstance(controller, str):
            ctrl = design_ctrl()
        N0 = ctrl.N if ctrl is not None else np.asarray(controller, dtype=float)
        rate = default_decay_rate(A, B, N0)
        if rate > 0:     # else A + BN is not Hurwitz: its own check refuses it below
            decay, decay_source = rate, "default: 0.5·min|Re λ(A + BN)|"
    des: ObserverDesign = synthesize_observer(A, Bf, C, Ef, lam, objective=objective, decay=decay, k_bound=k_bound,
                                              L_bound=L_bound, vertices=vertices, solver=solver, n_freq=n_freq)
    sample_summary = _check_samples(des, samples, C, Ef, n_freq, Bf) if samples else None
    if ctrl is None:
        ctrl = design_ctrl()
    cert = des.certificate_summary()
    cert["checks"] = {**cert["checks"], **{c.name: c.to_dict() for c in ctrl.checks}}
    cert["controller"] = ctrl.to_dict()
    if sample_summary is not None:
        cert["samples"] = sample_summary
    cert["passed"] = bool(cert["passed"] and ctrl.passed)
    record: dict[str, Any] = {
        "objective": objective, "decay": decay, "decay_source": decay_source if decay is not None else None,
        "k_bound": k_bound, "L_bound": L_bound,
        "robust_pct": robust_pct, "robust_params": names_used or None,
        "n_vertices": len(vparams) if vparams else 0, "n_samples": len(samples),
        "overrides": dict(params or {}), "plant_params": nom["params"], "bounds": des.bounds,
        "controller": controller if isinstance(controller, str) else "given",
        "controller_options": {k: v for k, v in dict(controller_options or {}).items() if k != "vertices"},
        "timings": des.timings, "notes": list(des.notes),
    }
    return GainSet(structure=S5.id, n=A.shape[0], m=C.shape[0], p=p, N=ctrl.N, L=des.L, k=des.k,
                   lam=tuple(lam), lam_design=tuple(des.lam_design), decay_rate=des.decay_rate, params=record,
                   certificate=cert, solver=des.solver, solver_status=des.solver_status,
                   solve_time_s=time.perf_counter() - t0, plant=_name(plant, plant_name),
                   state_names=_state_names(plant, A.shape[0]))


def _name(plant: Any, given: str | None) -> str | None:
    name = given if given is not None else getattr(plant, "name", None)
    return None if name is None else str(name)


def _state_names(plant: Any, n: int) -> tuple[str, ...]:
    names = tuple(str(x) for x in (getattr(plant, "state_names", ()) or ()))
    return names if len(names) == n else ()


def _check_samples(des: ObserverDesign, samples: list[dict[str, Any]], C: np.ndarray, Ef: np.ndarray,
                   n_freq: int, Bnom: np.ndarray) -> dict[str, Any]:
    """P-free certificate (and the claimed decay via the shifted SPR test) at interior samples."""
    worst = np.inf
    for i, s in enumerate(samples):
        check_time("checking the certificate at the robust box's interior samples", i, len(samples))
        Dv = des.D.copy()
        if des.D.size > 1:
            Dv = des.D * np.sum(Bnom * s["Bf"], axis=0) / np.sum(Bnom ** 2, axis=0)
        c = verify_certificate(s["A"], s["Bf"], C, Ef, np.minimum(s["lam"], 0.0), des.L, des.k, None, Dv,
                               n_freq=max(300, n_freq // 3), label=s["label"])
        c.raise_if_failed("robust certificate check failed")
        Ms = c.M + des.decay_rate * np.eye(c.M.shape[0])
        hm, _ = hurwitz_margin(Ms)
        fm = frequency_margin(Ms, s["Bf"], Dv[:, None] * c.H, n_freq=max(300, n_freq // 3)) if hm > 0 else {"min": -np.inf,
                                                                                           "high_freq": -np.inf}
        lo = min(fm["min"], fm["high_freq"])
        if not lo > 0:
            raise SynthesisError(f"robust certificate check failed at {s['label']}: the claimed decay "
                                 f"{des.decay_rate:.4g} 1/s is not confirmed there (shifted SPR margin {lo:.4g})",
                                 kind="certificate")
        worst = min(worst, c.check("spr_frequency").value)
    return {"n": len(samples), "passed": True, "min_spr_margin": float(worst)}


def certify_plant_gains(plant: Any, L: Any, k: Any, *, params: Mapping[str, float] | None = None,
                        decay: float | None = None, solver: str = "CLARABEL") -> Certificate:
    """Certificate of given (L, k) for a plant (e.g. a scenario's printed gains)."""
    nom = plant_arrays(_numeric(plant, params))
    return certify_observer(nom["A"], nom["Bf"], nom["C"], nom["Ef"], nom["lam"], L, k, decay=decay, solver=solver)


def synthesize_reduced_order(plant: Any, *, n1: float, n2: float, margin: float = 0.1, r: float = 1.0,
                             params: Mapping[str, float] | None = None, plant_name: str | None = None) -> GainSet:
    """S4 gains: L = Lc + margin·max(|Lc|, Fv/J) [5.18], PD gains n1, n2 > 0, scale r ≤ 1 [5.11].

    The plant must be the 1-DOF arm form x = [q, q̇], A = [[0, 1], [0, −Fv/J]], B = [0, 1/J]ᵀ,
    E = [0, 1]; J and Fv are read from the matrices. The gain set stores N = [−n1, −n2]
    (u = N x̂ convention), L as a (1, 1) array and n1, n2, r in ``params``.
    """
    t0 = time.perf_counter()
    for name, v in (("n1", n1), ("n2", n2)):
        if not (np.isfinite(v) and v > 0):
            raise SynthesisError(f"{name}: S4 PD gains must be positive, got {v!r}", kind="input")
    num = _numeric(plant, params)
    nom = plant_arrays(num)
    A, B, E = nom["A"], nom["B"], nom["Ef"]
    if A.shape != (2, 2) or nom["p"] != 1 or not np.allclose(E, [[0.0, 1.0]]) or abs(B[0, 0]) > 0 \
            or not np.allclose(A[0], [0.0, 1.0]) or abs(A[1, 0]) > 0:
        raise SynthesisError("S4 reduced-order rule needs the 1-DOF form x = [q, q̇], A = [[0,1],[0,−Fv/J]], "
                             "B = [0, 1/J]ᵀ, E = [0, 1]", kind="structural")
    J = 1.0 / B[1, 0]
    Fv = -A[1, 1] * J
    lam = float(nom["lam"][0])
    des = design_reduced_order(J, Fv, lam, margin=margin, n1=n1, r=r)
    N = np.array([[-float(n1), -float(n2)]])
    ctrl = check_controller(A, B, N, method="given")
    cert = {"passed": True, "checks": {**{c.name: c.to_dict() for c in des.checks},
                                       **{c.name: c.to_dict() for c in ctrl.checks}},
            "Lc": des.Lc, "margin_abs": des.margin_abs, "margin_rel": des.margin_rel}
    return GainSet(structure=S4.id, n=2, m=nom["C"].shape[0], p=1, N=N, L=np.array([[des.L]]), k=None,
                   lam=(lam,), lam_design=(min(lam, 0.0),), decay_rate=None,
                   params={"n1": float(n1), "n2": float(n2), "r": float(r), "margin": float(margin), "J": J, "Fv": Fv,
                           "overrides": dict(params or {}), "rule": "L = Lc + margin·max(|Lc|, Fv/J), [5.18]"},
                   certificate=cert, solver="closed-form", solver_status="ok", solve_time_s=time.perf_counter() - t0,
                   plant=_name(plant, plant_name), state_names=_state_names(plant, 2))

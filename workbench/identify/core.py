"""``identify``: from a measured record to a friction law and a plant with honest intervals.

Steps (the IDIM-LS method of the identification literature, Gautier; the EMPS benchmark's own):

1. zero-phase filtered differentiation of the position (:mod:`workbench.identify.signals`), the
   force used as recorded;
2. samples near v = 0 excluded: |v| ≤ v_min with v_min = 5·σ_v, σ_v the velocity error that
   the position noise (the encoder step, or the content above the cutoff) causes through the
   differentiator (:func:`~workbench.identify.signals.velocity_noise`): below it sign(v) is not
   known from the data — or given — and so is every sample within one period of the cutoff
   (⌈f_s/f_c⌉ samples) of such a sample: the filtered velocity there averages over a rest or a
   reversal; the filter's transients at both ends are dropped too;
3. least squares of u = J·a + Fv·v + F(v) + offset (:mod:`workbench.identify.fit`); when the
   record has a reference, the acceleration column is instrumented by the reference's
   acceleration (filtered the same way): in closed loop a force disturbance moves the measured
   acceleration, a regressor, and biases J in least squares (by about half a standard error on
   the coverage test's loop), while the reference does not depend on it — an instrumental-variable
   estimate in the spirit of the literature's IDIM-IV (which uses simulated regressors);
   ``instrument="none"`` gives plain IDIM-LS;
4. 95 % intervals θ̂ ± 1.96·σ from the autocorrelation-consistent covariance of
   :func:`workbench.identify.hac.ar_covariance` (an AR model of the residuals, corrected for the
   fit's absorption of them; or the Newey–West kernel estimate with ``covariance="newey-west"``),
   never the ordinary LS covariance (with autocorrelated residuals it is many times too small;
   both are reported in ``fit``);
5. identifiability: a Stribeck law is accepted only if its drop Fs − Fc, its vs (and a free δ)
   are supported by the data — enough samples at low speed (at least :data:`MIN_LOW_SAMPLES`
   with v_min < |v| < 3·vs), a drop whose interval lies above zero and is narrower than the
   value, vs and δ intervals narrower than their values, a well-conditioned information matrix
   (condition number of the column-scaled Jacobian below :data:`MAX_CONDITION`), estimates off the
   search bounds. Otherwise the parameters are reported not identifiable with the reason and the
   model falls back to the simpler law (free δ → δ = 2 → Coulomb + viscous), saying so.

``law="auto"`` (default) tries the exponential and rational Stribeck laws first and keeps the
richest one the data supports (the smaller residual when both are).

Examples
--------
>>> import numpy as np
>>> from workbench.identify import Record, identify
>>> t = np.arange(6000) * 1e-3
>>> q = 0.1 * np.sin(2 * np.pi * 0.5 * t)
>>> v = 0.1 * np.pi * np.cos(np.pi * t); a = -0.1 * np.pi**2 * np.sin(np.pi * t)
>>> u = 3.0 * a + 10.0 * v + 2.0 * np.sign(v) + 0.5
>>> res = identify(Record(t=t, position=q, force=u), law="coulomb")
>>> res.law, round(res.value("J"), 1), round(res.value("Fc"), 1)
('coulomb', 3.0, 2.0)
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from workbench.errors import DataError, IdentificationError
from workbench.identify.data import Record
from workbench.identify.fit import LAWS, STRIBECK_LAWS, LawFit, fit_law
from workbench.identify.hac import autocorrelation
from workbench.identify.signals import Derivatives, differentiate, lowpass, velocity_noise

__all__ = ["identify", "IdentificationResult", "Parameter", "Signals", "MIN_LOW_SAMPLES", "MAX_CONDITION",
           "Z95", "DEFAULT_DELTA"]

#: two-sided 95 % normal quantile
Z95 = 1.959963984540054
#: fewest samples on the Stribeck curve (v_min < |v| < 3·vs) to accept a Stribeck law
MIN_LOW_SAMPLES = 200
#: largest condition number of the column-scaled Jacobian of an accepted fit
MAX_CONDITION = 1e8
#: δ of the fixed-exponent fallback (Armstrong's Gaussian shape, SPEC §1)
DEFAULT_DELTA = 2.0
#: samples with |v| below this many velocity-noise standard deviations are excluded
V_MIN_SIGMAS = 5.0


@dataclass(frozen=True)
class Parameter:
    """One identified parameter with its 95 % interval.

    ``value``/``low``/``high`` are None when the parameter is not identifiable (``reason``
    says why); ``std`` is the HAC standard error, ``std_ols`` the ordinary one.
    """

    name: str
    value: float | None
    low: float | None
    high: float | None
    unit: str
    identifiable: bool
    reason: str = ""
    std: float | None = None
    std_ols: float | None = None

    def to_dict(self) -> dict[str, Any]:
        d = {"value": self.value, "low": self.low, "high": self.high, "unit": self.unit,
             "identifiable": self.identifiable}
        if self.reason:
            d["reason"] = self.reason
        if self.std is not None:
            d["std_hac"] = self.std
            d["std_ols"] = self.std_ols
        return d


@dataclass(frozen=True)
class Signals:
    """The signals of the fit on the record's time grid (for plots and the replay)."""

    t: np.ndarray
    position: np.ndarray          # filtered
    velocity: np.ndarray
    acceleration: np.ndarray
    force: np.ndarray             # filtered like the position
    used: np.ndarray              # bool: in the fit
    predicted: np.ndarray         # û of the accepted law
    residual: np.ndarray          # u − û, 0 where unused


@dataclass(frozen=True)
class IdentificationResult:
    """What :func:`identify` found (JSON schema in ``docs/cli.md``).

    Attributes
    ----------
    law : str
        The accepted law (a scenario-format name).
    requested : str
        ``auto`` or the law asked for.
    delta_fixed : float or None
        The fixed δ of an accepted Stribeck law (None: estimated, or no δ).
    parameters : mapping
        Name → :class:`Parameter` (J, Fv, Fc, Fs, vs, delta, offset; Fc_pos, Fc_neg for the
        asymmetric law).
    fit : mapping
        Residual statistics, the exclusion threshold, the filter, the HAC bandwidth, the
        ordinary-vs-HAC ratio, the fallbacks with their reasons.
    data : mapping
        The record's summary (:meth:`Record.describe`).
    signals : Signals
        Filtered signals and residuals (not in the JSON).
    record : Record
        The record itself (not in the JSON).
    rotary : bool
        Units: rad, N·m (True) or m, N (False).
    """

    law: str
    requested: str
    delta_fixed: float | None
    parameters: Mapping[str, Parameter]
    fit: Mapping[str, Any]
    data: Mapping[str, Any]
    signals: Signals = field(repr=False)
    record: Record = field(repr=False)
    rotary: bool = False
    law_fit: LawFit | None = field(default=None, repr=False)
    replay: Mapping[str, Any] | None = None

    def value(self, name: str) -> float:
        """The estimate of ``name``; raises KeyError when it is not identified."""
        p = self.parameters[name]
        if p.value is None:
            raise KeyError(f"{name}: not identifiable ({p.reason})")
        return float(p.value)

    def friction_law(self) -> Any:
        """The accepted friction law *with the offset folded in* (a constant force on the axis
        equals an asymmetric law: levels Fc ± offset, static Fs ± offset, the rest set shifted by
        the offset), without the viscous term (kept in the plant's A) — the law the plant of the
        scenario carries. A symmetric law is returned when the offset is zero."""
        from workbench.models.friction import asymmetric, law_from_spec

        spec = self.friction_spec()
        if spec["law"] != "asymmetric":
            return law_from_spec(spec["law"], **{k: v for k, v in spec.items() if k != "law"})
        return asymmetric(*(law_from_spec(b["law"], **{k: v for k, v in b.items() if k != "law"})
                            for b in (spec["positive"], spec["negative"])))

    def friction_spec(self) -> dict[str, Any]:
        """The scenario-format table of :meth:`friction_law` (numbers)."""
        p = {k: v.value for k, v in self.parameters.items()}
        if self.law == "asymmetric":
            pos, neg = p["Fc_pos"], p["Fc_neg"]
            base = {"law": "coulomb"}
            return {"law": "asymmetric", "positive": {**base, "Fc": pos}, "negative": {**base, "Fc": neg}}
        off = float(p.get("offset") or 0.0)
        levels = {"Fc": float(p["Fc"])}
        extra: dict[str, Any] = {}
        kind = "coulomb"
        if self.law in STRIBECK_LAWS:
            kind = self.law
            levels["Fs"] = float(p["Fs"])
            extra = {"vs": float(p["vs"]), "delta": float(p["delta"])}
        if off == 0.0:
            return {"law": kind, **levels, **extra}
        pos = {k: v + off for k, v in levels.items()}
        neg = {k: v - off for k, v in levels.items()}
        bad = [k for k, v in {**pos, **neg}.items() if v < 0]
        if bad:
            raise IdentificationError(f"offset {off:.4g} exceeds the Coulomb level {p['Fc']:.4g}: the offset cannot be "
                                      "folded into an asymmetric friction law (levels would be negative)")
        return {"law": "asymmetric", "positive": {"law": kind, **pos, **extra},
                "negative": {"law": kind, **neg, **extra}}

    def to_dict(self) -> dict[str, Any]:
        """The JSON of ``workbench identify`` (schema ``workbench.identify/1``, docs/cli.md)."""
        from workbench.io import to_jsonable

        out = {"schema": "workbench.identify/1", "law": self.law, "requested_law": self.requested,
               "delta_fixed": self.delta_fixed,
               "parameters": {k: p.to_dict() for k, p in self.parameters.items()},
               "fit": dict(self.fit), "data": dict(self.data)}
        if self.replay is not None:
            out["replay"] = dict(self.replay)
        return to_jsonable(out, nonfinite="null")


def _units(rotary: bool) -> dict[str, str]:
    if rotary:
        return {"J": "kg*m^2", "Fv": "N*m*s/rad", "Fc": "N*m", "Fs": "N*m", "vs": "rad/s", "delta": "1",
                "offset": "N*m", "Fc_pos": "N*m", "Fc_neg": "N*m"}
    return {"J": "kg", "Fv": "N*s/m", "Fc": "N", "Fs": "N", "vs": "m/s", "delta": "1", "offset": "N",
            "Fc_pos": "N", "Fc_neg": "N"}


def _interval(value: float, var: float, z: float) -> tuple[float, float, float]:
    sd = math.sqrt(var) if var > 0 else 0.0
    return value - z * sd, value + z * sd, sd


def _stribeck_problems(f: LawFit, speed: np.ndarray, used: np.ndarray, v_min: float) -> list[str]:
    """Why the Stribeck part of ``f`` is not supported by the data (empty: it is)."""
    th, names = f.theta, f.names
    Z95 = float(f.hac["critical_value"])
    out: list[str] = []
    drop = th["Fs"] - th["Fc"]
    drop_sd = math.sqrt(f.drop_var) if f.drop_var > 0 else float("inf")
    vs = th["vs"]
    n_low = int(np.count_nonzero(used & (speed < 3.0 * vs)))
    if n_low < MIN_LOW_SAMPLES:
        out.append(f"only {n_low} samples on the Stribeck curve (v_min = {v_min:.3g} < |v| < 3 vs = {3 * vs:.3g}); "
                   f"at least {MIN_LOW_SAMPLES} are needed: measure constant-velocity segments at low speeds "
                   "(`workbench experiment`)")
    if drop <= 0:
        out.append(f"estimated drop Fs - Fc = {drop:.3g} <= 0 (no Stribeck effect seen)")
    elif drop - Z95 * drop_sd <= 0:
        out.append(f"the drop Fs - Fc = {drop:.3g} has a 95 % interval reaching zero (+-{Z95 * drop_sd:.3g})")
    elif 2 * Z95 * drop_sd > drop:
        out.append(f"the drop Fs - Fc = {drop:.3g} has a 95 % interval wider than its value")
    for name in ("vs", "delta"):
        if name in names:
            i = names.index(name)
            sd = math.sqrt(max(f.cov[i, i], 0.0))
            if not math.isfinite(sd) or 2 * Z95 * sd > abs(th[name]):
                out.append(f"{name} = {th[name]:.3g} has a 95 % interval wider than its value (+-{Z95 * sd:.3g})")
    if not f.condition < MAX_CONDITION:
        out.append(f"information matrix near singular (condition number {f.condition:.3g} >= {MAX_CONDITION:.0e})")
    out.extend(f.notes)
    return out


def _label(law: str, delta: float | None) -> str:
    if law not in STRIBECK_LAWS:
        return law
    return f"{law} (delta {'free' if delta is None else f'fixed at {delta:g}'})"


def identify(record: Record, *, law: str = "auto", delta: float | None = None, cutoff_hz: float | None = None,
             v_min: float | None = None, lags: int | None = None, rotary: bool = False,
             filter_force: bool = False, prewhiten: bool = True, covariance: str = "ar",
             instrument: str = "auto") -> IdentificationResult:
    """Identify J, the friction law and the offset from ``record`` (module docstring).

    Parameters
    ----------
    record
        A :class:`~workbench.identify.data.Record` (:func:`~workbench.identify.data.load_record`).
    law
        ``"auto"`` or one of ``coulomb``, ``asymmetric``, ``stribeck-exp``, ``stribeck-rational``.
    delta
        Stribeck laws: fixed δ (None: estimated, falling back to δ = 2 when not identifiable).
    cutoff_hz
        Differentiation filter cutoff [Hz] (None: from the data).
    v_min
        Exclusion threshold |v| ≤ v_min [m/s] (None: 1 % of the 99th percentile of |v|).
    lags
        HAC bandwidth in samples (None: the Andrews rule).
    rotary
        Units rad, N·m, kg·m² instead of m, N, kg.
    filter_force
        Also filter the force with the position's filter (default False: the force is used as
        recorded, as in the EMPS reference method; filtering it alone, without filtering the
        sign(v) column, smears every velocity reversal into the residual).
    prewhiten
        ``covariance="newey-west"`` only: VAR(1) prewhitening (:func:`~workbench.identify.hac.newey_west`).
    covariance
        ``"ar"`` (default): the covariance from an AR model of the residuals with the fit's bias
        correction (:func:`~workbench.identify.hac.ar_covariance`, coverage-tested);
        ``"newey-west"``: the kernel (HAC) estimate with the fixed-b critical value.
    instrument
        ``"auto"`` (default): ``"reference"`` when the record has a reference column, else
        ``"none"``. ``"none"``: least squares (IDIM-LS). ``"reference"``: the acceleration column is
        instrumented by the reference's acceleration (filtered like the position): in closed loop
        a disturbance moves the measured acceleration and biases J in least squares; the reference
        is independent of it (needs a reference column).

    Returns
    -------
    IdentificationResult

    Raises
    ------
    DataError, IdentificationError
    """
    if instrument not in ("auto", "none", "reference"):
        raise DataError(f"--instrument: expected auto, none or reference, got {instrument!r}")
    if instrument == "auto":
        instrument = "none" if record.reference is None else "reference"
    if instrument == "reference" and record.reference is None:
        raise DataError("--instrument reference: the record has no reference column (--columns ...,reference=NAME)")
    if covariance not in ("ar", "newey-west"):
        raise DataError(f"covariance: expected 'ar' or 'newey-west', got {covariance!r}")
    if law != "auto" and law not in LAWS:
        raise DataError(f"--law: unknown law {law!r} (choose from auto, {', '.join(LAWS)})")
    if delta is not None and not (math.isfinite(delta) and delta > 0):
        raise DataError(f"--delta: expected a number > 0, got {delta!r}")
    fs = record.sample_rate
    der: Derivatives = differentiate(record.t, record.position, cutoff_hz)
    za = None if instrument == "none" else differentiate(record.t, record.reference, der.cutoff_hz).acceleration
    u = lowpass(record.force, fs, der.cutoff_hz) if filter_force else np.asarray(record.force, dtype=float)
    speed = np.abs(der.velocity)
    inner = np.zeros(record.n, dtype=bool)
    inner[der.border: record.n - der.border] = True
    p99 = float(np.percentile(speed[inner], 99))
    if p99 <= 0:
        raise DataError(f"{record.source}: the axis does not move (99 % of |v| is 0)")
    vmin_source = "given"
    if v_min is None:
        sv, sq, src = velocity_noise(record.position, fs, der.cutoff_hz)
        v_min = V_MIN_SIGMAS * sv
        vmin_source = f"{V_MIN_SIGMAS:g} sigma_v, sigma_v = {sv:.3g} from the position noise ({src})"
    elif not (math.isfinite(v_min) and v_min >= 0):
        raise DataError(f"--v-min: expected a number >= 0, got {v_min!r}")
    # a filtered sample averages the motion over about one period of the cutoff: within that
    # window of a rest or a reversal (|v| <= v_min) its sign and level are not the motion's
    slow = ~(speed > v_min)
    half = int(math.ceil(fs / der.cutoff_hz))
    near = np.convolve(slow.astype(float), np.ones(2 * half + 1), mode="same") > 0
    used = inner & ~near

    if law == "auto":
        chain: list[tuple[str, float | None]] = [(s, delta) for s in STRIBECK_LAWS]
        if delta is None:
            chain += [(s, DEFAULT_DELTA) for s in STRIBECK_LAWS]
        chain.append(("coulomb", None))
    elif law in STRIBECK_LAWS:
        chain = [(law, delta)] + ([(law, DEFAULT_DELTA)] if delta is None else []) + [("coulomb", None)]
    else:
        chain = [(law, None)]

    fallbacks: list[dict[str, Any]] = []
    rejected: dict[str, str] = {}
    accepted: LawFit | None = None
    i = 0
    while i < len(chain):
        name, d = chain[i]
        f = fit_law(name, der.acceleration, der.velocity, u, used, delta=d, lags=lags, prewhiten=prewhiten,
                     covariance=covariance, za=za)
        if name not in STRIBECK_LAWS:
            accepted = f
            break
        problems = _stribeck_problems(f, speed, used, v_min)
        if not problems:
            # auto: both shapes at this δ setting may be supported; keep the better one
            same = [j for j in range(i + 1, len(chain)) if chain[j][1] == d and chain[j][0] in STRIBECK_LAWS]
            if law == "auto" and same:
                g = fit_law(chain[same[0]][0], der.acceleration, der.velocity, u, used, delta=d, lags=lags,
                            prewhiten=prewhiten, covariance=covariance, za=za)
                if not _stribeck_problems(g, speed, used, v_min) and g.sse < f.sse:
                    f = g
            accepted = f
            break
        fallbacks.append({"law": _label(name, d), "reason": "; ".join(problems),
                          "estimates": {k: float(v) for k, v in f.theta.items()}})
        rejected.setdefault("drop", "; ".join(problems))
        i += 1
        if d is None and any(not p.startswith("delta") for p in problems):
            # the drop or vs itself is not supported: fixing δ cannot supply the missing
            # low-speed data; skip the fixed-δ variants of this shape
            chain = [c for j, c in enumerate(chain) if j < i or not (c[0] == name and c[1] is not None)]
    if accepted is None:  # pragma: no cover - the chain always ends in a linear law
        raise IdentificationError("no law could be fitted")
    params = _parameters(accepted, rotary, law, rejected)
    fit_info = _fit_info(accepted, der, u, used, v_min, vmin_source, record, fallbacks, speed)
    if instrument == "reference":
        fit_info["method"] = ("IDIM-IV (inverse dynamic model; the acceleration instrumented by the reference's "
                              "filtered acceleration, the other regressors their own instruments)")
    fit_info["instrument"] = instrument
    fit_info["sector_bound"] = _design_note(accepted, params)
    sig = Signals(t=record.t, position=der.position, velocity=der.velocity, acceleration=der.acceleration,
                  force=u, used=used, predicted=accepted.predicted, residual=accepted.residual)
    return IdentificationResult(law=accepted.law, requested=law, delta_fixed=accepted.delta_fixed,
                                parameters=MappingProxyType(params), fit=MappingProxyType(fit_info),
                                data=MappingProxyType(record.describe()), signals=sig, record=record,
                                rotary=rotary, law_fit=accepted)


def _parameters(f: LawFit, rotary: bool, requested: str, rejected: Mapping[str, str]) -> dict[str, Parameter]:
    units = _units(rotary)
    out: dict[str, Parameter] = {}
    names = list(f.names)
    th = dict(f.theta)
    cov, ols = f.cov, f.cov_ols
    if f.law == "asymmetric":         # Fc_pos = Fc + offset, Fc_neg = Fc − offset
        iFc, io = names.index("Fc"), names.index("offset")
        T = np.eye(len(names))
        T[iFc, io] = 1.0
        T[io, iFc], T[io, io] = 1.0, -1.0
        cov, ols = T @ cov @ T.T, T @ ols @ T.T
        th = {"J": th["J"], "Fv": th["Fv"], "Fc_pos": th["Fc"] + th["offset"], "Fc_neg": th["Fc"] - th["offset"]}
        names[iFc], names[io] = "Fc_pos", "Fc_neg"
    singular = not f.condition < MAX_CONDITION
    z = float(f.hac["critical_value"])
    for i, name in enumerate(names):
        lo, hi, sd = _interval(th[name], float(cov[i, i]), z)
        ok = not singular
        reason = "" if ok else f"information matrix near singular (condition number {f.condition:.3g})"
        if ok and name in ("J", "Fc", "Fs", "vs", "delta", "Fc_pos", "Fc_neg") and hi - lo > abs(th[name]):
            ok, reason = False, f"95 % interval wider than the value ({lo:.4g} .. {hi:.4g})"
        out[name] = Parameter(name, th[name] if ok else None, lo if ok else None, hi if ok else None,
                              units[name], ok, reason, sd, math.sqrt(max(float(ols[i, i]), 0.0)))
    if f.law == "coulomb":
        why = rejected.get("drop") or (f"law {requested!r} has no Stribeck curve" if requested == "coulomb"
                                       else "not part of the requested law")
        for name in ("Fs", "vs", "delta"):
            out[name] = Parameter(name, None, None, None, units[name], False,
                                  f"not identifiable: {why}; fell back to Coulomb + viscous"
                                  if "drop" in rejected else why)
    elif f.law in STRIBECK_LAWS and f.delta_fixed is not None:
        out["delta"] = Parameter("delta", f.delta_fixed, f.delta_fixed, f.delta_fixed, units["delta"], False,
                                 "fixed, not estimated" + (f" ({rejected['drop']})" if "drop" in rejected else ""))
    order = ("J", "Fv", "Fc", "Fs", "vs", "delta", "offset", "Fc_pos", "Fc_neg")
    return {k: out[k] for k in order if k in out}


def _design_note(f: LawFit, params: Mapping[str, Parameter]) -> dict[str, Any]:
    """λ of [6.5] of the identified law, or why the design theory does not apply and what to do."""
    from workbench.errors import NoFiniteSectorBound
    from workbench.models.friction import law_from_spec

    th = {k: p.value for k, p in params.items()}
    try:
        if f.law in STRIBECK_LAWS:
            law = law_from_spec(f.law, Fc=th["Fc"], Fs=th["Fs"], vs=th["vs"], delta=th["delta"])
        else:
            law = law_from_spec("coulomb", Fc=max(float(th.get("Fc") or th.get("Fc_pos") or 0.0), 0.0))
        return {"lambda": float(law.sector_bound(include_viscous=False)), "finite": True}
    except NoFiniteSectorBound as exc:
        return {"lambda": None, "finite": False, "reason": exc.reason,
                "what_to_do": "the SPR design needs a finite sector bound (SPEC §1): refit with --delta 1 (or any "
                              "delta >= 1), or measure the low-speed branch of the Stribeck curve "
                              "(`workbench experiment --speeds LO:HI:N`) so that delta is determined"}
    except (TypeError, ValueError) as exc:
        return {"lambda": None, "finite": False, "reason": str(exc)}


def _fit_info(f: LawFit, der: Derivatives, u: np.ndarray, used: np.ndarray, v_min: float, vmin_source: str,
              record: Record, fallbacks: list[dict[str, Any]], speed: np.ndarray) -> dict[str, Any]:
    e = f.residual[used]
    uu = u[used]
    rms = float(np.sqrt(np.mean(e ** 2)))
    ss_tot = float(np.sum((uu - uu.mean()) ** 2))
    ratio = [float(x) for x in np.asarray(f.hac["ratio"]).ravel()]
    return {
        "method": "IDIM-LS (inverse dynamic model, least squares)",
        "model": "u = J*a + Fv*v + F(v) + offset",
        "samples_used": int(np.count_nonzero(used)), "samples_total": record.n,
        "excluded_low_speed": int(np.count_nonzero(~used) - 2 * der.border),
        "border_samples": der.border, "v_min": v_min, "v_min_rule": vmin_source,
        "cutoff_hz": der.cutoff_hz, "cutoff_rule": der.cutoff_source, "motion_bandwidth_hz": der.bandwidth_hz,
        "filter": f"Butterworth order 4, zero-phase (filtfilt), central differences",
        "rms_residual": rms, "r2": 1.0 - float(e @ e) / ss_tot if ss_tot > 0 else None,
        "residual_lag1_autocorrelation": autocorrelation(e),
        "interval": ("95 %, estimate +- c sigma, sigma from the AR model of the residuals (bias-corrected), c = 1.96"
                     if f.hac.get("ar_order") is not None else
                     "95 %, estimate +- c sigma_HAC (Newey-West; c the fixed-b critical value of Kiefer-Vogelsang)"),
        "critical_value": float(f.hac["critical_value"]),
        "covariance": "ar-model" if f.hac.get("ar_order") is not None else "newey-west",
        "hac_lags": int(f.hac["lags"]), "hac_rule": f.hac["rule"],
        "hac_over_ols_std": dict(zip(f.names, ratio)),
        "condition_number": f.condition,
        "fallbacks": fallbacks,
        "samples_below_5_vmin": int(np.count_nonzero(used & (speed < 5 * v_min))),
    }


def covariance_lags_text(fit: dict[str, Any]) -> str:
    """The residual lags the intervals' covariance sums, in words, from an
    :class:`IdentificationResult`'s ``fit`` (``covariance`` ``ar-model``: the AR model of the
    residuals summed over that many lags; ``newey-west``: the HAC bandwidth)."""
    if fit.get("covariance") == "ar-model":
        return f"AR-model covariance over {fit['hac_lags']} lags"
    return f"HAC bandwidth {fit['hac_lags']} lags"

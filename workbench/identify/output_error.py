"""Output-error refinement: the identified model re-fitted on its simulation error in the loop.

IDIM-LS fits the inverse model to differentiated, noisy signals; errors in the regressors (the
encoder's quantisation through the double differentiation) and the closed loop (the controller
reacts to the disturbance) bias it slightly. The output-error method (the "OE" of the
identification literature, e.g. the EMPS reference's DIDIM) instead simulates the model in the
recorded loop, driven only by the recorded reference, and adjusts the parameters until the
simulated position matches the measured one: least squares of
q_sim(t_k; θ) − q_meas(t_k) over the record (samples off the filter borders), started from the
IDIM-LS estimate, by :func:`scipy.optimize.least_squares` (trust region, forward-difference
Jacobian with relative steps of 1e-3 of each parameter's scale).

Simulator: the workbench's exact one (:func:`workbench.identify.loop.run_loop` on
:mod:`workbench.verify.simulation.driven`), not CasADi. The loop has set-valued friction with
stick phases, an encoder quantiser, a saturation and a delay: the exact event-driven simulator
reproduces them as they are, while a CasADi (algorithmic-differentiation) formulation would need
a smooth regularised friction law and a smooth quantiser, i.e. a different model than the one
being identified and verified. The price is a finite-difference Jacobian (one simulation per
parameter per iteration).

Intervals: the prewhitened Newey–West sandwich (:func:`workbench.identify.hac.newey_west`) of the
simulation-error residuals with the output Jacobian. They are NOT calibrated: on twelve synthetic
closed-loop records (tests/identify/test_output_error_coverage.py, full tier) they cover the true
J, Fv, Fc, offset in 11, 8, 10, 8 of 12, because their standard errors are 0.65–0.97 of the
spread of the estimates and the refined estimates keep the disturbance-driven errors of the
inverse-model start (correlation 0.96 for Fv; mean Fv error +0.9 standard deviations). Treat
them as optimistic and prefer the IDIM intervals for the design box. Cost: one simulation of the whole
record per residual evaluation (``max_nfev``, default 40; a few seconds each for 25 000 samples).
"""
from __future__ import annotations

import dataclasses
import math
from types import MappingProxyType
from typing import Any

import numpy as np

from workbench.errors import DataError
from workbench.identify.core import IdentificationResult, Parameter
from workbench.identify.hac import newey_west
from workbench.identify.loop import CascadeLoop, run_loop
from workbench.identify.signals import quantisation_step

__all__ = ["refine_output_error"]


def _law(result: IdentificationResult, th: dict[str, float]) -> Any:
    from workbench.models.friction import asymmetric, law_from_spec

    off = th.get("offset", 0.0)
    if result.law in ("stribeck-exp", "stribeck-rational"):
        d = result.parameters["delta"].value
        mk = lambda s: law_from_spec(result.law, Fc=max(th["Fc"] + s * off, 0.0),  # noqa: E731
                                     Fs=max(th["Fs"] + s * off, th["Fc"] + s * off, 0.0), vs=abs(th["vs"]), delta=d)
    else:
        mk = lambda s: law_from_spec("coulomb", Fc=max(th["Fc"] + s * off, 0.0))  # noqa: E731
    return asymmetric(mk(+1.0), mk(-1.0))


def refine_output_error(result: IdentificationResult, loop: CascadeLoop, *, max_nfev: int = 40) -> IdentificationResult:
    """The output-error refinement of ``result`` in ``loop`` (module docstring).

    Parameters
    ----------
    result
        An IDIM-LS result whose record has a reference (law ``coulomb`` or a Stribeck law).
    loop
        The recorded loop.
    max_nfev
        Budget of residual evaluations (simulations) of the least-squares solver.

    Returns
    -------
    IdentificationResult
        Same law, refined values and intervals; ``fit["method"]`` says output error, with the
        RMS position error before and after and the number of simulations.
    """
    from scipy.optimize import least_squares

    rec = result.record
    if rec.reference is None:
        raise DataError("--method output-error: the record needs a reference column (--columns ...,reference=NAME)")
    if result.law == "asymmetric":
        raise DataError("--method output-error: refine the coulomb law (the asymmetric law is the same fit)")
    names = ["J", "Fv", "Fc", "offset"] + (["Fs", "vs"] if result.law in ("stribeck-exp", "stribeck-rational") else [])
    th0 = {k: result.value(k) for k in names}
    scale = np.array([max(abs(th0[k]), 1e-6) for k in names])
    q = quantisation_step(rec.position)
    b = int(result.fit["border_samples"])
    x0 = [float(rec.position[0]), float(result.signals.velocity[0])]
    n_sims = [0]

    def simulate(p: np.ndarray) -> np.ndarray:
        th = dict(zip(names, (p * scale).tolist()))
        n_sims[0] += 1
        run = run_loop(th["J"], th["Fv"], _law(result, th), 0.0, loop, rec.reference, rec.sample_rate,
                       quantisation=q, x0=x0)
        n = min(run.x.shape[0], rec.n)
        e = np.zeros(rec.n)
        e[:n] = run.x[:n, 0] - rec.position[:n]
        e[:b] = 0.0
        e[rec.n - b:] = 0.0
        return e

    e0 = simulate(np.ones(len(names)))
    lo = np.array([1e-6 if k in ("J", "vs", "Fc", "Fs") else -np.inf for k in names])
    sol = least_squares(simulate, np.ones(len(names)), bounds=(lo, np.full(len(names), np.inf)), method="trf",
                        diff_step=1e-3, max_nfev=max_nfev, x_scale=1.0)
    e = sol.fun
    Jm = sol.jac / scale[None, :]               # d e/d p → d e/d θ (θ = p·scale)
    cov, info = newey_west(Jm, e)
    z = float(info["critical_value"])
    th = dict(zip(names, (sol.x * scale).tolist()))
    params = dict(result.parameters)
    for i, k in enumerate(names):
        sd = math.sqrt(max(float(cov[i, i]), 0.0))
        old = params[k]
        params[k] = Parameter(k, th[k], th[k] - z * sd, th[k] + z * sd, old.unit, True, "", sd,
                              math.sqrt(max(float(info["ols_cov"][i, i]), 0.0)))
    rms = lambda x: float(np.sqrt(np.mean(x[b: rec.n - b] ** 2)))  # noqa: E731
    fit = dict(result.fit)
    fit.update({"method": "output error (simulation error of the position in the recorded loop, exact simulator), "
                          "started from the inverse-model (IDIM) estimate",
                "rms_position_error_idim": rms(e0), "rms_position_error": rms(e), "simulations": n_sims[0],
                "solver_status": str(sol.message), "idim_estimates": th0,
                "interval": ("95 %, Newey-West sandwich of the simulation error (not calibrated: too narrow on "
                             "synthetic closed-loop data)"),
                "critical_value": z, "hac_lags": int(info["lags"])})
    return dataclasses.replace(result, parameters=MappingProxyType(params), fit=MappingProxyType(fit), law_fit=None)

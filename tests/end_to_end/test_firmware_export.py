"""The exported C module (workbench.firmware) against the Python loop it was written from.

Reference: :class:`~workbench.verify.simulation.sampled.CompensatorRun`, the per-sample update
the sampled-data simulator runs.  The C step is driven with the readings of a Python-run
sampled simulation of the §6.5 arm at 5 kHz with the 3.835e-5 rad encoder (SPEC §6), 10 s, and
must give the same commands:

* double: 1e-12 relative to the largest command.  Both evaluate the same products in IEEE double
  (only the summation order of the small matrix–vector products differs, ~1e-16 per operation);
  the observer is a contraction (spectral radius of Φ < 1), so those round-off differences do
  not accumulate beyond ~1e-16/(1 − ρ(Φ)) ≈ 1e-13 of the largest command.
* float: the bound ``_float_bound`` derived below from the float epsilon and the same
  accumulation factor.

Then the closed loop is simulated with the compiled step in place of the Python one: the
sampled-data verdict (workbench.rate: at rest to the encoder's resolution inside the bound in
counts) is the same.  Quantisation makes the path itself sensitive to round-off (a reading that
flips sends the loop along another path), so the trajectories are not compared sample by sample.
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.firmware import C_FLAGS, CompiledStep, compile_module, export_c, find_compiler
from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import closed_loop, initial_state
from workbench.verify.simulation.sampled import ENCODER_RESOLUTION, DiscreteCompensator, simulate_sampled

pytestmark = pytest.mark.skipif(find_compiler() is None, reason="no C compiler (cc/gcc/clang) on PATH")

ARM = "thesis-6.5-rotating-arm"
T_RUN = 10.0


class _Recorder:
    """CompensatorRun that records the readings it is given and the commands it sends."""

    def __init__(self, comp):
        self.run = comp.runner()
        self.y, self.u, self.ws = [], [], []

    def reset(self, y0, z0):
        self.y0, self.z0 = np.array(y0), np.array(z0)
        self.run.reset(y0, z0)

    def step(self, y):
        u = self.run.step(y)
        self.y.append(np.array(y, dtype=float))
        self.u.append(self.run.u_cmd.copy())
        self.ws.append(self.run.w.copy())
        self.w, self.z_obs = self.run.w, self.run.z_obs
        return u


@pytest.fixture(scope="module")
def arm_run(tmp_path_factory):
    r = get_scenario(ARM).resolve()
    dc = DiscreteCompensator.from_design(r, rate=5000.0, encoder_step=ENCODER_RESOLUTION)
    rec = {}

    def factory(comp):
        rec["r"] = _Recorder(comp)
        return rec["r"]

    z0 = initial_state(r)
    tr = simulate_sampled(dc, z0, T_RUN, controller=factory)
    return r, dc, z0, tr, rec["r"], tmp_path_factory


def _drive(step, rec):
    """Commands and compensation velocities of ``step`` driven with the recorded readings."""
    step.reset(rec.y0, rec.z0)
    out, ws = [], []
    for y in rec.y:
        step.step(y)
        out.append(step.u_cmd.copy())
        ws.append(np.array(step.w, dtype=float))
    return np.array(out), np.array(ws)


def _float_bound(dc):
    """|u_C − u_Py| / max|u| in single precision: every stored constant and state carries a
    relative error ε32 = 2⁻²⁴; the observer accumulates them over 1/(1 − ρ(Φ)) samples, and the
    command multiplies the estimate by ‖N‖ and the compensation slope.  A factor 10 covers the
    constant terms of a handful of operations per entry."""
    eps = 2.0 ** -24
    rho = float(np.max(np.abs(np.linalg.eigvals(dc.Phi))))
    return 10.0 * eps / (1.0 - rho)


def test_exported_module_compiles_with_warnings_as_errors(arm_run):
    _, dc, *_, tmp = arm_run
    for prec in ("double", "float"):
        mod = export_c(dc, tmp.mktemp(f"c_{prec}"), prefix="arm", precision=prec)
        compile_module(mod)          # raises with the compiler's message on any warning
        text = mod.source.read_text() + mod.header.read_text()
        assert "malloc" not in text and "static " in text
        assert all(f in C_FLAGS for f in ("-std=c99", "-Wall", "-Wextra", "-Werror"))


@pytest.mark.parametrize("prec", ["double", "float"])
def test_c_step_reproduces_the_python_commands_over_10_s(arm_run, prec):
    _, dc, _, tr, rec, tmp = arm_run
    assert tr.completed and len(rec.y) == int(T_RUN * 5000) + 1
    mod = export_c(dc, tmp.mktemp(f"drive_{prec}"), prefix="arm", precision=prec)
    step = CompiledStep(compile_module(mod), mod)
    u_c, w_c = _drive(step, rec)
    u_py, w_py = np.array(rec.u), np.array(rec.ws)    # what the Python step did in the loop
    bound = 1e-12 if prec == "double" else _float_bound(dc)
    # F̂ jumps by 2·s·F̂c where w changes sign: a sample whose w is within round-off of 0 may take
    # the other branch in the other arithmetic.  Such samples must have |w| within the bound of
    # zero; every other sample agrees to the bound (the observer does not see F̂: the
    # compensation cancels in it [6.10], so a branch difference does not propagate).
    same = np.all(np.sign(w_c) == np.sign(w_py), axis=1)
    w_scale = float(np.max(np.abs(w_py)))
    assert np.all(np.abs(w_py[~same]) <= bound * w_scale), (prec, np.abs(w_py[~same]).max() / w_scale)
    if prec == "double":
        assert same.all()
    err = float(np.max(np.abs(u_c[same] - u_py[same])) / np.max(np.abs(u_py)))
    assert err <= bound, (prec, err, bound)


def test_closed_loop_with_the_compiled_step_gives_the_same_verdict(arm_run):
    """The sampled-data verdict rule (workbench.rate.sampled_run_verdict: at rest to the encoder's
    resolution inside the bound in counts, or a cycle of the sampled map) gives the same outcome
    for the run with the C step in the loop as for the Python run."""
    from workbench.pipeline import equilibria_of
    from workbench.rate import sampled_run_verdict

    r, dc, z0, tr, _, tmp = arm_run
    mod = export_c(dc, tmp.mktemp("loop"), prefix="arm")
    lib = compile_module(mod)
    tr_c = simulate_sampled(dc, z0, T_RUN, controller=CompiledStep.factory(lib, mod))
    bound = equilibria_of(closed_loop(r))[1]
    why_py, e_py, _ = sampled_run_verdict(dc, tr, bound=bound)
    why_c, e_c, _ = sampled_run_verdict(dc, tr_c, bound=bound)
    assert e_py["outcome"] == e_c["outcome"] == "rest", (why_py, why_c)
    assert not why_py and not why_c

"""From design to firmware: a :class:`~workbench.verify.simulation.sampled.DiscreteCompensator`
written as a C99 module, and that module compiled and run in the simulated loop.

:func:`export_c` writes three files into a folder: ``<prefix>.h`` (the state struct, the
constants and the two functions), ``<prefix>.c`` (their code) and ``README.md`` (units, sign
conventions, what to call each sample).  The module has no heap, no globals and no
dependency beyond ``<math.h>`` (``floor``, ``exp``, ``pow``, ``sqrt``): the state lives in a
struct the caller owns, so one module serves several axes.  ``double`` by default; single
precision (``float``, for a controller without a double-precision FPU) with
``precision="float"``.

Per sample the generated ``<prefix>_step`` does exactly the update of
:class:`~workbench.verify.simulation.sampled.CompensatorRun` (steps 1–5 of the
DiscreteCompensator's docstring; SPEC [6.10], [6.11] in discrete time): difference the
position readings for the velocity channels, evaluate the stacked linear map of [ξ; ỹ] (the
velocity estimate w, the rest value h, the linear control, the observer display and Φξ + Γ_y ỹ),
the compensation F̂(w) (or clip(h) at w = 0), the DAC rounding and the saturation, the delay
line, and the observer update with the command the plant receives.

**Why a plain template and not CasADi's code generation.**  The update is a handful of
fixed-size matrix–vector products, one branch on the sign of w, a friction law and a ring
buffer.  CasADi generates C for expression graphs of smooth functions: the branch on w = 0,
the clip, ``floor`` for the DAC and the delay line's state are outside what its code generator
writes naturally (each would be an ``if_else`` evaluating both branches), and its output names
every constant ``casadi_c0``… in work arrays the caller must size and pass, which is the
opposite of a readable firmware module with the constants named and documented.  A template
keeps the generated code line-for-line the Python reference (so the harness test can compare
them to round-off) and keeps the constants in the header with their meaning.

:func:`compile_module` builds the exported module into a shared library with the system C
compiler (``cc``/``gcc``, ``-std=c99 -Wall -Wextra -Werror``), and :class:`CompiledStep` drives
it through :mod:`ctypes` with the interface of ``CompensatorRun`` (``reset``, ``step``, ``w``,
``z_obs``), so :func:`~workbench.verify.simulation.sampled.simulate_sampled` can run the compiled
firmware step in the loop (``controller=CompiledStep.factory(lib)``).

Examples
--------
>>> import tempfile
>>> from workbench.verify.simulation.sampled import DiscreteCompensator
>>> dc = DiscreteCompensator.from_design("thesis-6.5-rotating-arm", rate=5000.0,
...                                      encoder_step=3.835e-5)
>>> out = export_c(dc, tempfile.mkdtemp(), prefix="arm")
>>> sorted(p.name for p in out.files)
['README.md', 'arm.c', 'arm.h']
"""
from __future__ import annotations

import ctypes
import math
import os
import pathlib
import re
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.errors import CompensatorError, NumericalError
from workbench.io import OutputSet

__all__ = ["export_c", "export_design", "ExportedModule", "compile_module", "CompiledStep", "find_compiler",
           "PRECISIONS", "C_FLAGS"]

PRECISIONS = ("double", "float")
#: Flags the exported module must compile cleanly with.
C_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")


@dataclass(frozen=True)
class ExportedModule:
    """The files of an exported C module.

    Attributes
    ----------
    header, source, readme
        Paths of ``<prefix>.h``, ``<prefix>.c`` and ``README.md``.
    prefix
        The C identifier prefix of every name in the module.
    precision
        ``"double"`` or ``"float"``.
    sizes
        The array sizes: ``ny`` readings, ``nu`` commands, ``nq`` compensation rows, ``nxi``
        controller states, ``nobs`` observer columns, ``delay`` samples.
    """

    header: pathlib.Path
    source: pathlib.Path
    readme: pathlib.Path
    prefix: str
    precision: str
    sizes: dict[str, int]

    @property
    def files(self) -> tuple[pathlib.Path, ...]:
        return (self.header, self.source, self.readme)

    @property
    def monitor_size(self) -> int:
        """Entries of the optional monitor output: w (nq), z_obs (nobs), applied command (nu)."""
        s = self.sizes
        return s["nq"] + s["nobs"] + s["nu"]


# ============================================================================ code generation
def _lit(x: float, precision: str) -> str:
    """A C literal that reads back as exactly ``x`` (17 significant digits; 9 and ``f`` in float)."""
    x = float(x)
    if math.isinf(x):
        return "HUGE_VAL" if x > 0 else "(-HUGE_VAL)"
    if precision == "float":
        s = f"{x:.9g}"
        s = s if any(c in s for c in ".en") else s + ".0"
        return s + "f"
    s = repr(x)
    return s if any(c in s for c in ".en") else s + ".0"


def _array(name: str, A: np.ndarray, precision: str, comment: str, real: str) -> str:
    A = np.atleast_2d(np.asarray(A, dtype=float))
    rows, cols = A.shape
    if rows == 0 or cols == 0:
        return f"/* {name}: empty ({comment}) */\n"
    body = ",\n".join("    {" + ", ".join(_lit(v, precision) for v in row) + "}" for row in A)
    return f"/* {comment} */\nstatic const {real} {name}[{rows}][{cols}] = {{\n{body}\n}};\n"


def _check_prefix(prefix: str) -> str:
    if not isinstance(prefix, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,30}", prefix):
        raise CompensatorError(f"prefix: must be a C identifier (letters, digits, _; not starting with "
                               f"a digit; ≤ 31 characters), got {prefix!r}")
    return prefix


def _sources(comp: Any, prefix: str, precision: str, title: str) -> tuple[str, str, str, dict[str, int]]:
    """(header, source, readme, sizes) of the module."""
    f = comp.form
    P, U = prefix, prefix.upper()
    real = "float" if precision == "float" else "double"
    fn = (lambda name: f"{name}f") if precision == "float" else (lambda name: name)
    nxi, ny, nu, nq, nobs = f.nxi, f.m_ext, f.r, f.q, comp.n_obs
    d = int(comp.delay_samples)
    M = comp.stacked()
    o = 2 * nq + nu
    acts = comp.acts
    lo, hi = comp.rest_interval
    cps = np.asarray(comp.system.compensations, dtype=float)
    has_comp = any(acts)
    with_c = bool(np.any(comp.Gamma_c != 0))
    diff = comp.velocity_outputs == "difference"
    der = [(i, int(f.deriv_of[i])) for i in range(ny) if f.deriv_of[i] >= 0]
    names = list(f.channel_names)
    sizes = {"ny": ny, "nu": nu, "nq": nq, "nxi": nxi, "nobs": nobs, "delay": d}
    obs_names = list(comp.system.state_names[comp.system.n:])
    sat = comp.saturation
    L = lambda x: _lit(x, precision)  # noqa: E731

    chan_doc = "\n".join(
        f" *   y[{i}]  {names[i]}"
        + (f"  (quantised by the encoder, step {comp.encoder_step[i]:.6g})" if comp.encoder_step[i] > 0 else "")
        + ((f"  (velocity: computed here as the backward difference of y[{f.deriv_of[i]}]; the entry "
            "is read only at the first sample)" if diff else "  (velocity: read as given)")
           if f.deriv_of[i] >= 0 else "")
        for i in range(ny))
    header = f"""/* {P}.h -- {title}
 *
 * Generated by workbench (``workbench export``) from a DiscreteCompensator: the observer and
 * friction compensation of the design, discretised at {comp.rate:.10g} Hz ({comp.discretization}).
 * C99, no heap, no globals: the caller owns one {P}_state per axis.
 *
 * Call once:        {P}_init(&s, y0, z_obs0);
 * Call per sample:  {P}_step(&s, y, u, NULL);   -- right after reading the encoder at t_k;
 *                   write u to the DAC / drive.  See README.md.
 *
 * Readings y[{U}_NY] (SI units: rad or m; rad/s or m/s for velocity channels):
{chan_doc}
 * Command u[{U}_NU]: actuator torque/force [N m or N], positive in the direction of positive
 *   position (the sign convention of the plant model, x' = A x - B F(E x) + B u).
 */
#ifndef {U}_H
#define {U}_H

#include <stddef.h>

typedef {real} {P}_real;

#define {U}_NY   {ny}    /* measured channels per sample */
#define {U}_NU   {nu}    /* commands per sample */
#define {U}_NQ   {nq}    /* compensation rows (one per friction contact) */
#define {U}_NXI  {nxi}    /* controller (observer) states */
#define {U}_NOBS {nobs}    /* observer estimate entries reported in the monitor */
#define {U}_DELAY {d}   /* computation/transport delay [samples] the observer accounts for */
#define {U}_MONITOR ({U}_NQ + {U}_NOBS + {U}_NU)  /* monitor entries: w, z_obs, applied u */
#define {U}_SAMPLE_PERIOD {L(comp.T)}   /* [s]: call {P}_step once per period */

typedef struct {{
    {P}_real xi[{max(nxi, 1)}];        /* controller state xi_k */
    {P}_real y_prev[{ny}];     /* processed readings of the previous sample */
    {P}_real u_line[{max(d * nu, 1)}];    /* commands on their way to the plant (delay line) */
    unsigned int head;         /* oldest entry of the delay line */
    unsigned long k;           /* samples done since init (saturates) */
}} {P}_state;

/* Start the compensator: y0 are the readings at the first sample (velocity channels: the known
 * initial velocity, usually 0), z_obs0 the initial observer estimate ({", ".join(obs_names) or "none"}). */
void {P}_init({P}_state *s, const {P}_real y0[{U}_NY], const {P}_real z_obs0[{max(nobs, 1)}]);

/* One sample: readings y -> command u to send now.  monitor (may be NULL) receives
 * w[NQ] (velocities at which the compensation was evaluated), z_obs[NOBS] (the observer
 * estimate at this sample) and the command the plant receives during this sample ({U}_DELAY
 * samples old). */
void {P}_step({P}_state *s, const {P}_real y[{U}_NY], {P}_real u[{U}_NU], {P}_real *monitor);

/* sizeof({P}_state), for bindings that allocate the state themselves. */
size_t {P}_state_size(void);

#endif /* {U}_H */
"""
    # ---- source
    law_rows = []
    for j in range(nq):
        for br in range(2):
            kind, fc, fs, vs, dl, fv = cps[j, br]
            law_rows.append(f"    {{{L(kind)}, {L(fc)}, {L(fs)}, {L(vs)}, {L(dl)}, {L(fv)}}}")
    law = (f"/* compensation laws F^_j: rows [2j] branch w > 0, [2j+1] branch w < 0; columns KIND (0 Coulomb,\n"
           f" * 1 exponential Stribeck, 2 rational Stribeck, 3 square root), Fc, Fs, vs, delta, Fv [N m, rad/s]:\n"
           f" * g(s) = Fc + (Fs - Fc) shape(s/vs) + Fv s, F^(w) = g+(w) for w > 0, -g-(-w) for w < 0 */\n"
           f"static const {real} LAW[{2 * nq}][6] = {{\n" + ",\n".join(law_rows) + "\n};\n")
    acts_c = ", ".join("1" if a else "0" for a in acts)
    consts = [
        f"static const {real} S_COMP = {L(f.s)};   /* compensation scale s */",
        f"static const {real} DAC_STEP = {L(comp.dac_step)};   /* command resolution (0: none) */",
        f"static const {real} U_MAX = {L(sat)};   /* command saturation (HUGE_VAL: none) */",
        f"static const int ACTS[{nq}] = {{{acts_c}}};   /* compensation row j acts */",
        _array("REST_LO", np.asarray(lo).reshape(1, -1), precision,
               "rest interval of F^_j at w = 0, lower ends [6.11]", real).rstrip(),
        _array("REST_HI", np.asarray(hi).reshape(1, -1), precision, "upper ends", real).rstrip(),
        _array("MAP", M, precision,
               f"stacked linear map of v = [xi; y~] ({nxi} + {ny} columns): rows 0..{nq - 1} w, "
               f"{nq}..{2 * nq - 1} h (F^ at w = 0), {2 * nq}..{o - 1} linear command, "
               f"{o}..{o + nobs - 1} observer estimate, then Phi xi + Gamma_y y~ ({nxi} rows)", real).rstrip(),
        _array("ALLOC", f.alloc, precision, "allocation Gamma of the compensation to the inputs",
               real).rstrip() if has_comp else "",
        _array("GAMMA_U", comp.Gamma_u, precision, "Gamma_u: observer input matrix of the applied command "
                                                    "minus the compensation", real).rstrip() if nxi else "",
        _array("GAMMA_C", comp.Gamma_c, precision, "Gamma_c: compensation the actuator cannot apply",
               real).rstrip() if (nxi and with_c) else "",
        _array("DXI_INV", np.linalg.inv(f.Dxi) if nxi else np.zeros((0, 0)), precision,
               "inverse of the observer display D_xi (init: xi0 = D_xi^-1 (z_obs0 - D_y y0))", real).rstrip()
        if nxi else "",
        _array("DY", f.Dy, precision, "observer display D_y", real).rstrip() if nxi else "",
    ]
    nv = nxi + ny
    lines = []
    a = lines.append
    a(f"/* {P}.c -- generated by workbench (see {P}.h and README.md). */")
    a(f'#include "{P}.h"')
    a("#include <math.h>")
    a("")
    a("\n".join(c for c in consts if c))
    a("")
    a(law)
    a(f"static {real} branch_g(const {real} *r, {real} s)")
    a("{")
    a(f"    {real} u, ud;")
    a(f"    if (r[0] == {L(0)}) return r[1] + r[5] * s;")
    a(f"    if (r[0] == {L(3)}) return r[2] - r[1] * {fn('sqrt')}(s) + r[5] * s;")
    a(f"    if (r[3] <= {L(0)}) return r[1] + r[5] * s;")
    a("    u = s / r[3];")
    a(f"    ud = (r[4] == {L(2)}) ? u * u : ((r[4] == {L(1)}) ? u : {fn('pow')}(u, r[4]));")
    a(f"    if (r[0] == {L(1)}) return r[1] + (r[2] - r[1]) * {fn('exp')}(-ud) + r[5] * s;")
    a(f"    return r[1] + (r[2] - r[1]) / ({L(1)} + ud) + r[5] * s;")
    a("}")
    a("")
    a(f"size_t {P}_state_size(void) {{ return sizeof({P}_state); }}")
    a("")
    a(f"void {P}_init({P}_state *s, const {P}_real y0[{U}_NY], const {P}_real z_obs0[{max(nobs, 1)}])")
    a("{")
    a("    int i, j;")
    if nxi:
        a(f"    {real} e[{nxi}];")
        a(f"    for (i = 0; i < {nxi}; ++i) {{")
        a("        e[i] = z_obs0[i];")
        a(f"        for (j = 0; j < {ny}; ++j) e[i] -= DY[i][j] * y0[j];")
        a("    }")
        a(f"    for (i = 0; i < {nxi}; ++i) {{")
        a(f"        s->xi[i] = {L(0)};")
        a(f"        for (j = 0; j < {nxi}; ++j) s->xi[i] += DXI_INV[i][j] * e[j];")
        a("    }")
    else:
        a("    (void)z_obs0;")
        a(f"    s->xi[0] = {L(0)};")
        a("    (void)j;")
    a(f"    for (i = 0; i < {ny}; ++i) s->y_prev[i] = y0[i];")
    a(f"    for (i = 0; i < {max(d * nu, 1)}; ++i) s->u_line[i] = {L(0)};")
    a("    s->head = 0u;")
    a("    s->k = 0ul;")
    a("}")
    a("")
    a(f"void {P}_step({P}_state *s, const {P}_real y[{U}_NY], {P}_real u[{U}_NU], {P}_real *monitor)")
    a("{")
    a(f"    {real} v[{nv}], out[{M.shape[0]}], fh[{nq}], sf[{nq}], ua[{nu}];")
    a("    int i, j;")
    a(f"    for (i = 0; i < {nxi}; ++i) v[i] = s->xi[i];")
    a(f"    for (i = 0; i < {ny}; ++i) v[{nxi} + i] = y[i];")
    if diff and der:
        a("    if (s->k > 0ul) {   /* velocity channels: backward difference of the readings */")
        for i, j in der:
            a(f"        v[{nxi + i}] = (y[{j}] - s->y_prev[{j}]) / {U}_SAMPLE_PERIOD;")
        a("    }")
    a(f"    for (i = 0; i < {M.shape[0]}; ++i) {{")
    a(f"        out[i] = {L(0)};")
    a(f"        for (j = 0; j < {nv}; ++j) out[i] += MAP[i][j] * v[j];")
    a("    }")
    a(f"    for (j = 0; j < {nq}; ++j) {{   /* compensation F^_j at w_j [6.10], clip(h_j) at w_j = 0 [6.11] */")
    a(f"        {real} w = ACTS[j] ? out[j] : {L(0)};")
    a(f"        if (!ACTS[j]) fh[j] = {L(0)};")
    a(f"        else if (w > {L(0)}) fh[j] = branch_g(LAW[2 * j], w);")
    a(f"        else if (w < {L(0)}) fh[j] = -branch_g(LAW[2 * j + 1], -w);")
    a(f"        else fh[j] = out[{nq} + j] < REST_LO[0][j] ? REST_LO[0][j] : "
      f"(out[{nq} + j] > REST_HI[0][j] ? REST_HI[0][j] : out[{nq} + j]);")
    a("        sf[j] = S_COMP * fh[j];")
    a("        if (monitor) monitor[j] = w;")
    a("    }")
    a(f"    for (i = 0; i < {nu}; ++i) {{   /* command: linear part + allocated compensation, DAC, saturation */")
    a(f"        {real} c = out[{2 * nq} + i];")
    if has_comp:
        a(f"        for (j = 0; j < {nq}; ++j) c += ALLOC[i][j] * sf[j];")
    a(f"        if (DAC_STEP > {L(0)}) c = DAC_STEP * {fn('floor')}(c / DAC_STEP + {L(0.5)});")
    a("        if (c > U_MAX) c = U_MAX;")
    a("        if (c < -U_MAX) c = -U_MAX;")
    a("        u[i] = c;")
    if d:
        a(f"        ua[i] = s->u_line[s->head * {nu} + i];   /* sent {d} sample(s) ago: what the plant gets now */")
        a(f"        s->u_line[s->head * {nu} + i] = c;")
    else:
        a("        ua[i] = c;")
    a("    }")
    if d:
        a(f"    s->head = (s->head + 1u) % {d}u;")
    a("    if (monitor) {")
    a(f"        for (i = 0; i < {nobs}; ++i) monitor[{nq} + i] = out[{o} + i];")
    a(f"        for (i = 0; i < {nu}; ++i) monitor[{nq + nobs} + i] = ua[i];")
    a("    }")
    if nxi:
        a(f"    for (i = 0; i < {nxi}; ++i) {{   /* observer: xi+ = Phi xi + Gamma_u (u_applied - s Gamma F^) + Gamma_y y~"
          + (" + Gamma_c s F^" if with_c else "") + " */")
        a(f"        {real} x = out[{o + nobs} + i];")
        a(f"        for (j = 0; j < {nu}; ++j) {{")
        a(f"            {real} vj = ua[j];")
        if has_comp:
            a(f"            int l; for (l = 0; l < {nq}; ++l) vj -= ALLOC[j][l] * sf[l];")
        a("            x += GAMMA_U[i][j] * vj;")
        a("        }")
        if with_c:
            a(f"        for (j = 0; j < {nq}; ++j) x += GAMMA_C[i][j] * sf[j];")
        a("        s->xi[i] = x;")
        a("    }")
    a(f"    for (i = 0; i < {ny}; ++i) s->y_prev[i] = v[{nxi} + i];")
    a("    if (s->k + 1ul != 0ul) s->k += 1ul;   /* saturating: k > 0 marks every sample after the first */")
    if not has_comp:
        a("    (void)sf;")
    a("}")
    source = "\n".join(lines) + "\n"

    vel = [f"`y[{i}]` {names[i]}" for i, _ in der]
    readme = f"""# {P}: {title}

Generated by `workbench export` from the design's DiscreteCompensator (C99, `{real}`).

## Files
- `{P}.h`: the state struct `{P}_state`, the sizes and the two functions.
- `{P}.c`: the code; the constants (matrices of the discretised observer, the compensation law,
  DAC step, saturation) are at its top with their meaning.

## What to call
```c
#include "{P}.h"
static {P}_state axis;                  /* one per axis; owned by you */
{P}_real y0[{U}_NY] = {{ /* first readings */ }}, z0[{max(nobs, 1)}] = {{0}};
{P}_init(&axis, y0, z0);                /* once, before the first sample */

/* every {comp.T * 1e6:.6g} us ({comp.rate:.10g} Hz), in the timer interrupt: */
{P}_real y[{U}_NY], u[{U}_NU];
/* y[...] = encoder count * step (rad or m) */
{P}_step(&axis, y, u, NULL);
/* write u to the drive */
```
The loop the design was verified with (`workbench verify --rate {comp.rate:g}`) reads the
encoder at t_k, calls the step, and the command reaches the plant {comp.delay_samples} sample(s)
later (`{U}_DELAY`), then held until the next change (zero-order hold).  If your drive applies
the command with a different delay, export with `--delay-samples` matching it: the step feeds
its observer with the command the plant is receiving, which it knows only through that number.

## Units and signs
- Readings `y` in SI units: {", ".join(f"`y[{i}]` {names[i]}" for i in range(ny))}.  Position
  readings are the encoder count times the step ({", ".join(f"{q:.6g}" for q in comp.encoder_step if q > 0) or "no quantisation"}).
{"- Velocity channels " + ", ".join(vel) + (" are computed by the step (backward difference of the position reading); pass the initial velocity in `y0`, any value later." if diff else " are read as given (a tachometer).") if vel else "- No velocity channel is read: the observer estimates it."}
- Command `u` [N m or N], positive in the direction of positive position; saturation
  {"none" if math.isinf(sat) else f"±{sat:g}"}, DAC step {comp.dac_step:g} (0: none).
- Observer estimate (monitor): {", ".join(obs_names) or "none"}.

## Checks done by the workbench
The test suite compiles this module with `-std=c99 -Wall -Wextra -Werror -pedantic`, drives it
with the encoder sequence of a sampled-data simulation and compares the commands with the
Python loop (1e-12 relative in double), and simulates the closed loop with the compiled step in
the loop against the exact Filippov plant.
"""
    return header, source, readme, sizes


def export_c(comp: Any, directory: str | os.PathLike[str], *, prefix: str = "wb_comp",
             precision: str = "double", title: str | None = None) -> ExportedModule:
    """Write a C99 module of a DiscreteCompensator into ``directory`` (all files or none).

    Parameters
    ----------
    comp
        A :class:`~workbench.verify.simulation.sampled.DiscreteCompensator`.
    directory
        Output folder (created if missing).
    prefix
        C identifier prefix (file names ``<prefix>.h``, ``<prefix>.c``).
    precision
        ``"double"`` (default) or ``"float"``.
    title
        One-line description in the file headers (default: structure and rate).

    Returns
    -------
    ExportedModule
    """
    prefix = _check_prefix(prefix)
    if precision not in PRECISIONS:
        raise CompensatorError(f"precision: expected 'double' or 'float', got {precision!r}")
    if not all(np.all(np.isfinite(a)) for a in (comp.Phi, comp.Gamma_u, comp.Gamma_y, comp.stacked())):
        raise NumericalError("export: the discretised compensator has non-finite entries")
    title = title or f"observer + friction compensation ({comp.form.structure}) at {comp.rate:.10g} Hz"
    header, source, readme, sizes = _sources(comp, prefix, precision, title)
    d = pathlib.Path(directory)
    out = OutputSet()
    paths = (d / f"{prefix}.h", d / f"{prefix}.c", d / "README.md")
    for path, text in zip(paths, (header, source, readme)):
        out.add(path, lambda p, t=text: p.write_text(t, encoding="utf-8"))
    out.commit()
    return ExportedModule(*paths, prefix=prefix, precision=precision, sizes=sizes)


# ============================================================================ compile and run
def find_compiler() -> str | None:
    """The system C compiler (``$CC``, else ``cc``, ``gcc``, ``clang``), or None."""
    for name in ([os.environ["CC"]] if os.environ.get("CC") else []) + ["cc", "gcc", "clang"]:
        path = shutil.which(name)
        if path:
            return path
    return None


def compile_module(module: ExportedModule, *, out_dir: str | os.PathLike[str] | None = None,
                   extra_flags: Sequence[str] = ("-O2",)) -> pathlib.Path:
    """Compile an exported module into a shared library with :data:`C_FLAGS` (warnings are
    errors).  Raises :class:`~workbench.errors.NumericalError` with the compiler's first lines
    when it fails, or when no compiler is found."""
    cc = find_compiler()
    if cc is None:
        raise NumericalError("compile: no C compiler found (set CC or install gcc)")
    out_dir = pathlib.Path(out_dir or tempfile.mkdtemp(prefix="wb_firmware_"))
    lib = out_dir / f"lib{module.prefix}.so"
    cmd = [cc, *C_FLAGS, *extra_flags, "-shared", "-fPIC", "-o", str(lib), str(module.source), "-lm"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        first = " | ".join((proc.stderr or proc.stdout).strip().splitlines()[:4])
        raise NumericalError(f"compile: {cc} failed: {first}")
    return lib


class CompiledStep:
    """The compiled firmware step with the interface of
    :class:`~workbench.verify.simulation.sampled.CompensatorRun` (``reset``, ``step``, ``w``,
    ``z_obs``, ``u_cmd``), driven through :mod:`ctypes`.

    ``step`` returns the command the plant receives during the sample (the monitor's applied
    command), ``u_cmd`` the command the firmware sent at this sample.
    """

    def __init__(self, library: str | os.PathLike[str], module: ExportedModule) -> None:
        self.lib = ctypes.CDLL(str(library))
        self.module = module
        P = module.prefix
        self.ct = ctypes.c_float if module.precision == "float" else ctypes.c_double
        self.np_t = np.float32 if module.precision == "float" else np.float64
        self._init = getattr(self.lib, f"{P}_init")
        self._step = getattr(self.lib, f"{P}_step")
        size = getattr(self.lib, f"{P}_state_size")
        size.restype = ctypes.c_size_t
        self._state = ctypes.create_string_buffer(int(size()))
        ptr = ctypes.POINTER(self.ct)
        self._init.argtypes = [ctypes.c_void_p, ptr, ptr]
        self._init.restype = None
        self._step.argtypes = [ctypes.c_void_p, ptr, ptr, ptr]
        self._step.restype = None
        s = module.sizes
        self.nq, self.nobs, self.nu, self.ny = s["nq"], s["nobs"], s["nu"], s["ny"]
        self._y = np.zeros(self.ny, dtype=self.np_t)
        self._u = np.zeros(self.nu, dtype=self.np_t)
        self._mon = np.zeros(module.monitor_size, dtype=self.np_t)
        self._ptr = ptr
        self.w = np.zeros(self.nq)
        self.z_obs = np.zeros(self.nobs)
        self.u_cmd = np.zeros(self.nu)

    @classmethod
    def factory(cls, library: str | os.PathLike[str], module: ExportedModule) -> Any:
        """``controller=`` argument of :func:`simulate_sampled`: a fresh step per run."""
        return lambda comp: cls(library, module)

    def _p(self, a: np.ndarray) -> Any:
        return a.ctypes.data_as(self._ptr)

    def reset(self, y0: Any, z_obs0: Any) -> None:
        y0 = np.ascontiguousarray(y0, dtype=self.np_t).reshape(self.ny)
        z = np.ascontiguousarray(z_obs0, dtype=self.np_t).reshape(-1)
        z = z if z.size else np.zeros(1, dtype=self.np_t)
        self._init(self._state, self._p(y0), self._p(z))

    def step(self, y: Any) -> np.ndarray:
        self._y[:] = np.asarray(y, dtype=float).reshape(self.ny)
        self._step(self._state, self._p(self._y), self._p(self._u), self._p(self._mon))
        m = self._mon.astype(float)
        self.w = m[:self.nq]
        self.z_obs = m[self.nq:self.nq + self.nobs]
        self.u_cmd = self._u.astype(float)
        return m[self.nq + self.nobs:].copy()


# ============================================================================ the command
def export_design(scenario: Any, out_dir: str | os.PathLike[str], *, rate: float,
                  gains: Any = None, overrides: Any = None, precision: str = "double",
                  prefix: str = "wb_comp", **options: Any) -> dict[str, Any]:
    """``workbench export``: the scenario's design (its gains, or a gain-set file's) as a C99
    module in ``out_dir``.

    Parameters
    ----------
    scenario
        Built-in name, TOML path or :class:`~workbench.models.scenario.Scenario`.
    out_dir
        Output folder.
    rate
        Sample rate [Hz].
    gains
        Path of a gain-set JSON (``workbench synthesize -o``), or None for the scenario's gains.
    overrides
        Design or plant parameter values (a gain set's recorded design values apply first).
    precision, prefix
        See :func:`export_c`.
    **options
        ``discretization``, ``encoder_step``, ``dac_step``, ``saturation``, ``delay_samples``,
        ``velocity_outputs`` of the :class:`~workbench.verify.simulation.sampled.DiscreteCompensator`.

    Returns
    -------
    dict
        JSON-ready summary: files, sizes, the sampling set-up.
    """
    from workbench.models.scenario import Scenario, load_scenario
    from workbench.pipeline import design_from_gainset, gains_from_gainset
    from workbench.verify.simulation.sampled import DiscreteCompensator

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    over = dict(overrides or {})
    g = None
    if gains is not None:
        over = design_from_gainset(gains, sc) | over
        g = gains_from_gainset(gains, sc)
    comp = DiscreteCompensator.from_design(sc, g, rate=rate, overrides=over, **options)
    mod = export_c(comp, out_dir, prefix=prefix, precision=precision,
                   title=f"{sc.name}: observer + friction compensation at {comp.rate:.10g} Hz")
    return {"scenario": sc.name, "structure": sc.structure, "precision": precision,
            "files": [str(p) for p in mod.files], "sizes": mod.sizes, "sampling": comp.describe(),
            "gains": "scenario's gains" if gains is None else f"gain set {gains}"}

"""Compiled (numba) kernels of the closed-loop simulator: the one-contact encoding and the rules
of the event loop every encoding shares.

Everything that runs per step is compiled with numba (``@njit(cache=True)``, numpy error model):
the static friction branches (from the ``kernel_params`` rows of ``docs/ARCHITECTURE.md``; the one
compiled twin of the NumPy reference ``workbench.models.friction.branch_force`` /
``branch_slope``), the force/field/Jacobian of every Filippov mode of one contact, the dense output
of the Dormand–Prince 5(4) pair, the switching (guard) functions, root finding on the dense output,
and the event/transition logic of one contact.  The loop that runs them — for one contact and for
p contacts alike — is :func:`workbench.verify.simulation._event_loop.run_chunk`; Python only calls
it repeatedly (every ``max_steps`` steps) to check the wall-clock budget and to collect the output
buffers.  Its one-contact fast path (``E_unit`` None) uses from here the scalar field of the common
modes, the guards on scalar quartics (:func:`locate_one`), the decision table
:func:`handle_event`, the rest projection (:func:`project_rest`) and the Zeno resolution
(:func:`zeno_hold`).

All loop data travel in one packed float64 array ``P`` (:func:`pack` of
``ClosedLoop.kernel_data()``, or ``ClosedLoop.packed()``): rows ``0..nz-1`` the matrix A, then the
7 vectors b, c, d, g, h, Aᵀc, Aᵀg, the two friction rows, the two compensation rows and the scalar
table (``SC_*``) as the last row.  Calls between compiled functions cost per array argument, so
the hot path — the field of the common modes (``rhs_slip``, ``rhs_reg``), 6 times per step, and
the detection of the linear guards on scalar quartics — is written flat with scalar helpers only.

The rules of the event loop that do not depend on the number of contacts live here once and
are used with the unit encoding of p contacts (``_units``) too: the event detection on the dense
output (:func:`detect`) and its root finder (:func:`illinois`), the step-size and NaN rule
(:func:`step_bounds`, :func:`step_control`, :func:`step_after_event`), the Zeno ring
(:func:`zeno_tick`, :func:`zeno_may_resolve`) and the Filippov transition rules, each written
once and called by both handlers (:func:`handle_event` here, ``_units.handle`` for units):

* the hold rule (stick on v = 0, sliding on w = 0, p contacts held together):
  :func:`may_hold` — the equivalent value passes :func:`hold_margins` (its interval widened by
  the round-off band tolR, [2.5], [3.2], [6.11]) and the surface attracts (m = r·β > 0;
  repulsive sliding is not chosen, SPEC §2, [4.14]–[4.19]);
* the exit rule of a held value: the same margins :func:`hold_margins` as its guards, so a
  value is held and released by one test (with tol = 0 they are :func:`rest_margins`, the rest
  test of the equilibrium-set bound);
* the rest rule on a surface whose value does not enter its own rate (g·d = 0, S3, S5):
  :func:`rests_on_surface`, with the band wtol and the scale max(1, ‖A‖∞) (:func:`rest_scale`);
* the Zeno resolution: the hold rule :func:`may_hold` on the state projected onto the surface
  (a value held by it passes its exit guards, so the resolution is not undone at once);
* the modes of a start (:func:`initial_modes_p` here, ``_units.classify``): a start within the
  guard offset vtol of a surface is on it and takes the mode an arrival would give it, by the
  rules above, so no event happens at t = 0.

Tolerances of the event logic (all in the scalar table; defined once for both encodings in
``loop._hold_tolerances``, ``loop._surface_offset``, ``loop._surface_band``): ``tolR`` =
max(1e−12·max|bound|, ‖c·A‖₁/(c·b)·(atol + rtol·|z0|∞)) the band of the hold rule, for holding
and for leaving alike (:func:`hold_margins` says why this size); ``tolF`` = max(100·rtol, 1e−12)·max|bound| for the
decisions at a repulsive stick interval (S6's extremal equilibria [7.12]) (``SC_TOLR``/``SC_TOLF``
for the stick interval, ``SC_TOLRH`` for the compensation law's own hull); ``vtol`` (≈ 1e−3·atol) the offset
of the v and w guards (a state leaves a surface only by more than vtol, so round-off cannot
re-trigger the surface just left); ``wtol`` = max(1, ‖g‖₁)·(atol + rtol·|z0|∞), what one accepted
step may err in w, the band of the rest on w = 0 when g·d = 0.
Zeno guard (in the event loop, :func:`zeno_hold`): one ring per unit, as for p contacts — the
friction contact (guards G_V, G_FHI, G_FLO) and the compensation (G_W, G_HHI, G_HLO),
``ZENO_RINGS`` rings; ZENO_RING handled events of a unit within ``zeno_dt`` are an
accumulation; it is resolved once per unit by sticking (F_eq may be held: :func:`may_hold`, the
band tolR) or by sliding/resting on w = 0, else the run stops with status "zeno".

The closed loop (ARCHITECTURE.md, SPEC §3) is

    ż = A z − b·F(c·z) + d·s·F̂(g·z),

with ``F`` the plant friction (set-valued at v = c·z = 0) and ``F̂`` the compensation law (its value
at w = g·z = 0 is clip(h·z) to the comp law's rest interval).  For a merged loop (S6) ``F`` is the
net law F − s·F̂ and the compensation terms are absent.

Modes (``mode code = 10*fm + cm``):

    fm  0 STICK           v ≡ 0, F = F_eq (attracting rest / sliding on v = 0)
        1 SLIP_POS        v > 0, F = +g⁺(v)
        2 SLIP_NEG        v < 0, F = −g⁻(|v|)
        3 REST_REPULSIVE  v ≡ 0 on the repulsive part of the rest set (non-unique, flagged)
    cm  0 COMP_NONE       no compensation term (s = 0, d = 0 or merged)
        1 COMP_POS        w > 0, s·F̂ = +s·ĝ⁺(w)
        2 COMP_NEG        w < 0, s·F̂ = −s·ĝ⁻(|w|)
        3 COMP_ZERO       w ≡ 0: Filippov sliding on w = 0 (only possible when g·d ≠ 0, F̂ equivalent
                          value), or, when g·d = 0, the value clip(h·z) [6.11] while the state rests on
                          w = 0: entered when w = 0 is reached with |ẇ| ≤ wtol·max(1, ‖A‖∞) (or by
                          the Zeno resolution), held while |w| ≤ wtol

Within a mode the field is smooth; the friction branch is continued beyond its surface
analytically (δ = 1, 2) or by its tangent at 0, so RK stages that overshoot the surface see a
smooth field, and the event is located on the dense output.

Event kinds (``EV_*``): slip_to_stick, stick_to_slip, crossing, comp_crossing, repulsive, zeno,
comp_slide, comp_release.

Guards (``G_*``), all "mode valid while φ ≤ 0, event when φ becomes > 0":

    G_V    slip modes: −v − vtol (slip⁺), v − vtol (slip⁻)
    G_FHI  stick modes: F_eq − hi − tolR           (leave stick upwards; :func:`hold_margins`)
    G_FLO  stick modes: lo − F_eq − tolR           (leave stick downwards)
    G_W    comp±: −w − vtol (comp⁺), w − vtol (comp⁻)
    G_HHI  COMP_ZERO: F̂_eq − ĥi − t̂olR  (g·d ≠ 0; :func:`hold_margins`), or w − wtol (g·d = 0)
    G_HLO  COMP_ZERO: l̂o − F̂_eq − t̂olR  (g·d ≠ 0), or −w − wtol (g·d = 0)

Hand-written on purpose (not generated): the Filippov transition rules of :func:`handle_event`
(they are a decision table over signs of one-sided derivatives / the equivalent force, which no
code generator produces), the tolerance logic that makes them robust to round-off, and the
saltation-matrix update.  The vector field of each mode of the generic loop above is tiny (a matrix
product, two friction branch evaluations and at most a 2×2 solve), so it is written directly here
rather than generated per structure.
"""
from __future__ import annotations

import sys as _sys
import time as _time

import numpy as np

from workbench.verify.simulation._blas import preload_cython_blas

preload_cython_blas()   # before numba's first compile/cache load: it would import all of scipy.linalg
from numba import njit as _numba_njit  # noqa: E402
from numba.core import event as _nb_event
from numba.core import types as _nb_types

# --- kernel_params columns: defined once, next to the laws (numba freezes them as constants) --
from workbench.models.friction import (COL_DELTA as DELTA, COL_FC as FC, COL_FS as FS,  # noqa: E402
                                       COL_FV as FV, COL_KIND as KIND, COL_VS as VS)
#: the kernel kinds of models.friction.KERNEL_KINDS this twin evaluates (``_gs``, ``_gsl``, ``_g0``;
#: any other kind gives NaN there, and ClosedLoop refuses it before a run)
TWIN_KINDS: tuple[int, ...] = (0, 1, 2, 3)

# --- friction modes / compensation modes ------------------------------------------------------
STICK, SLIP_POS, SLIP_NEG, REST_REPULSIVE = 0, 1, 2, 3
COMP_NONE, COMP_POS, COMP_NEG, COMP_ZERO = 0, 1, 2, 3

# --- event kinds ------------------------------------------------------------------------------
EV_SLIP_TO_STICK = 0
EV_STICK_TO_SLIP = 1
EV_CROSSING = 2
EV_COMP_CROSSING = 3
EV_REPULSIVE = 4
EV_ZENO = 5
EV_COMP_SLIDE = 6
EV_COMP_RELEASE = 7
EVENT_NAMES = ("slip_to_stick", "stick_to_slip", "crossing", "comp_crossing", "repulsive",
               "zeno", "comp_slide", "comp_release")

# --- guards -----------------------------------------------------------------------------------
G_V, G_FHI, G_FLO, G_W, G_HHI, G_HLO = 0, 1, 2, 3, 4, 5
NG = 6

# --- packed parameter array P -----------------------------------------------------------------
# rows: [0, nz) A | nz + VB..VGA vectors | nz + R_FR + (0, 1) friction | nz + R_CP + (0, 1)
# compensation | last row: scalar table
VB, VC, VD, VG, VH, VCA, VGA = 0, 1, 2, 3, 4, 5, 6
NV = 7
R_FR = 7
R_CP = 9
N_EXTRA = 12

# --- scalar table (last row of P) -------------------------------------------------------------
SC_S = 0        # compensation scale s
SC_CB = 1       # c·b  (> 0)
SC_CD = 2       # c·d
SC_GB = 3       # g·b
SC_GD = 4       # g·d  (set to exactly 0 when structurally zero)
SC_LO = 5       # stick interval for F (net law), lower end
SC_HI = 6       # upper end
SC_CPLO = 7     # comp law rest interval (clip of h·z), lower end
SC_CPHI = 8
SC_CHLO = 9     # hull of the comp law's one-sided limits at w = 0 (COMP_ZERO sliding)
SC_CHHI = 10
SC_TOLF = 11    # force tolerance of the stick decisions
SC_VTOL = 12    # offset of the v / w guards
SC_WTOL = 13    # |w| threshold leaving COMP_ZERO when g·d = 0
SC_ETA = 14     # switch-model band
SC_EPS = 15     # arctan steepness
SC_KAPPA = 16   # switch-model stuck decay rate
SC_MERGED = 17
SC_HASCOMP = 18
SC_REPULSIVE = 19  # 1 when the stick interval is repulsive (one-sided fields point away)
SC_METHOD = 20
SC_TOLRH = 21   # tolR of the compensation law's own interval (F̂ units; sliding on w = 0, g·d ≠ 0)
SC_TOLR = 22    # tolR of the stick interval: the hold rule, the exit guards (:func:`hold_margins`)
NSC = 23        # and the Zeno resolution

METHOD_EXACT, METHOD_SWITCH, METHOD_ARCTAN = 0, 1, 2

# --- run status -------------------------------------------------------------------------------
ST_CONTINUE = 0
ST_COMPLETED = 1
ST_MAX_EVENTS = 2
ST_WALL_TIME = 3
ST_ZENO = 4
ST_STEP_UNDERFLOW = 5
ST_NONFINITE = 6
STATUS_NAMES = ("running", "completed", "max_events", "wall_time", "zeno", "step_size_underflow",
                "nonfinite")

# integer state vector ist of the event loop (``_event_loop.run_chunk``, every p): handled events,
# segment start stored, steps, rejected steps, steps since the last store, last point stored,
# Zeno resolutions
I_NEV, I_STARTED, I_NSTEP, I_NREJ, I_SINCE, I_LASTST, I_NZENO = range(7)
NIST = 7

# Dormand–Prince 5(4) coefficients (Dormand & Prince 1980; dense output of Hairer's DOPRI5)
_A21 = 1.0 / 5.0
_A31, _A32 = 3.0 / 40.0, 9.0 / 40.0
_A41, _A42, _A43 = 44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0
_A51, _A52, _A53, _A54 = 19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0
_A61, _A62, _A63 = 9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0
_A64, _A65 = 49.0 / 176.0, -5103.0 / 18656.0
_A71, _A73, _A74 = 35.0 / 384.0, 500.0 / 1113.0, 125.0 / 192.0
_A75, _A76 = -2187.0 / 6784.0, 11.0 / 84.0
_E1, _E3, _E4 = 71.0 / 57600.0, -71.0 / 16695.0, 71.0 / 1920.0
_E5, _E6, _E7 = -17253.0 / 339200.0, 22.0 / 525.0, -1.0 / 40.0
_D1, _D3 = -12715105075.0 / 11282082432.0, 87487479700.0 / 32700410799.0
_D4, _D5 = -10690763975.0 / 1880347072.0, 701980252875.0 / 199316789632.0
_D6, _D7 = -1453857185.0 / 822651844.0, 69997945.0 / 29380423.0

ZENO_RING = 64
# one Zeno ring per unit, as the unit encoding (guard gid belongs to unit gid // GUARDS_PER_UNIT):
# the friction contact (G_V, G_FHI, G_FLO) and the compensation (G_W, G_HHI, G_HLO)
GUARDS_PER_UNIT = 3
ZENO_RINGS = 2

_JIT = dict(cache=True, error_model="numpy")
_JIT_INLINE = dict(cache=True, error_model="numpy", inline="always")


def njit(fn=None, **options):
    """``numba.njit`` that compiles one specialisation per argument *types*, not per literal value.

    Numba types a constant argument of a call between compiled functions (``EV_ZENO``,
    ``COMP_POS``, the ``0`` a counter starts from) as a literal and compiles the callee once per
    value: 15 copies of ``_record``, 4 of ``forces_s``.  Here every call from compiled code is
    typed with the literal types widened (``Literal[int](3)`` → ``int64``), so each helper is
    compiled once; the literal converts to the widened type at the call.  Calls from Python are
    untouched (Python values never type as literals).
    """
    if fn is None:
        return lambda f: njit(f, **options)
    try:
        disp = _numba_njit(**options)(fn)
    except RuntimeError as exc:   # "cannot cache function ...: no locator available": no folder
        if not options.get("cache"):   # numba may write to (the source's, NUMBA_CACHE_DIR, ~/.cache)
            raise
        _cache_notice(f"numba finds no writable cache folder ({_first_line(exc)})")
        disp = _numba_njit(**{k: v for k, v in options.items() if k != "cache"})(fn)
    else:
        _guard_cache(disp)
    plain = disp.get_call_template

    def get_call_template(args, kws):
        return plain(tuple(_nb_types.unliteral(a) for a in args),
                     {k: _nb_types.unliteral(v) for k, v in kws.items()})

    disp.get_call_template = get_call_template
    return disp


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


_IN_MEMORY = ("the simulator's kernels are compiled in memory for this run (to keep them, point "
              "NUMBA_CACHE_DIR to a writable folder)")


def _cache_notice(reason: str, consequence: str = _IN_MEMORY) -> None:
    """One warning line on stderr per process: numba's cache of the kernels is damaged or
    unusable (the run goes on; it only costs the compile time)."""
    from workbench.cache import notice

    notice(f"{reason}: {consequence}", key="numba-cache")


def _sources_digest() -> str:
    """The digest of every kernel source (:func:`~workbench.verify.simulation.aot.source_digest`,
    the key of the compiled module), computed once."""
    global _SOURCES_DIGEST
    if _SOURCES_DIGEST is None:
        from workbench.verify.simulation.aot import source_digest

        _SOURCES_DIGEST = source_digest()
    return _SOURCES_DIGEST


_SOURCES_DIGEST: str | None = None


def _guard_cache(disp) -> None:
    """Make numba's on-disk cache of ``disp`` (``cache=True``) fresh and best effort.

    Fresh: numba keys a cached kernel by its own file's time stamp and size only, so a kernel
    that calls into another file (``run_chunk`` inlines ``_kernels``' and ``_units``' rules)
    would load its old machine code after that other file changed.  The key here also holds
    the digest of every kernel source (:func:`_sources_digest`), so a change of any of them
    compiles every kernel again.

    A cache index or data file that does not load (truncated, empty, garbage: numba raises
    ``UnpicklingError``, ``EOFError``, ...) is a miss: the kernel is compiled again and the
    function's index is reset, so the fresh compile replaces the damaged entry. A save that
    fails (read-only or full folder, ``ulimit -f``: ``OSError``) keeps the compiled kernel in
    memory. Either way one warning line (:func:`_cache_notice`), never a failed command."""
    cache = getattr(disp, "_cache", None)
    cfile = getattr(cache, "_cache_file", None)
    if cfile is not None and hasattr(cfile, "_source_stamp"):
        cfile._source_stamp = (cfile._source_stamp, _sources_digest())
    load, save = getattr(cache, "load_overload", None), getattr(cache, "save_overload", None)
    if load is None or save is None:
        return

    def load_overload(sig, target_context):
        try:
            return load(sig, target_context)
        except Exception as exc:  # noqa: BLE001 - any damage of a file numba wrote: recompile
            _cache_notice(f"numba's cache in {getattr(cache, 'cache_path', '?')} is damaged ({_first_line(exc)})",
                          "the kernels are compiled again and the damaged entries replaced")
            try:
                cache.flush()          # an empty index: the compile below writes a sound entry
            except Exception:  # noqa: BLE001 - an unwritable folder: the save is skipped too
                pass
            return None

    def save_overload(sig, data):
        try:
            save(sig, data)
        except Exception as exc:  # noqa: BLE001 - full, read-only, size-limited folder
            _cache_notice(f"numba's cache in {getattr(cache, 'cache_path', '?')} cannot be written "
                          f"({_first_line(exc)})")

    cache.load_overload = load_overload
    cache.save_overload = save_overload


class _CompileNotice(_nb_event.Listener):
    """Announces on stderr (never stdout: ``--json`` stays clean) that a kernel of the
    workbench is being compiled — which happens only on a cache miss: the first run after an
    install or a change of the kernel sources; warm runs load the cache and print nothing.

    One line when the outermost compilation of a ``workbench`` kernel starts and one with its
    duration when it ends; on a terminal the first line is a progress line counting the kernels
    compiled so far.  Registered once, at the import of this module (numba's event API)."""

    def __init__(self) -> None:
        self.depth = 0
        self.count = 0
        self.t0 = 0.0
        self.name = ""
        self.total_s = 0.0   # seconds spent compiling workbench kernels in this process

    @staticmethod
    def _write(text: str) -> None:
        try:
            _sys.stderr.write(text)
            _sys.stderr.flush()
        except (OSError, ValueError, AttributeError):   # closed or missing stderr
            pass

    def on_start(self, event) -> None:
        self.depth += 1
        fn = getattr(event.data.get("dispatcher"), "py_func", None)
        if self.depth == 1:
            self.name = ""
            if fn is None or not str(getattr(fn, "__module__", "")).startswith("workbench."):
                return
            self.name, self.count, self.t0 = fn.__name__, 0, _time.perf_counter()
            tty = getattr(_sys.stderr, "isatty", lambda: False)()
            self._write(f"compiling the simulator, once: {self.name} … (a one-off after an install or an "
                        f"update: it cannot be interrupted, may take a minute or more, and counts against "
                        f"--wall-time)" + ("" if tty else "\n"))
        elif self.name:
            self.count += 1
            if getattr(_sys.stderr, "isatty", lambda: False)():
                self._write(f"\rcompiling the simulator, once: {self.name} … {self.count} kernels")

    def on_end(self, event) -> None:
        self.depth -= 1
        if self.depth == 0 and self.name:
            dt = _time.perf_counter() - self.t0
            self.total_s += dt
            head = "\r" if getattr(_sys.stderr, "isatty", lambda: False)() else ""
            self._write(f"{head}compiling the simulator, once: {self.name} … done in {dt:.1f} s "
                        f"(cached for later runs)\n")
            self.name = ""


_COMPILE_NOTICE = _CompileNotice()
_nb_event.register("numba:compile", _COMPILE_NOTICE)


def compile_seconds() -> float:
    """Seconds this process has spent compiling the workbench's kernels (0.0 on warm runs,
    which load numba's cache); the wall-time budget names them when they used it up
    (:func:`workbench.verify.budget.check_phase`)."""
    return _COMPILE_NOTICE.total_s


@njit(**_JIT)
def pack(A, V, fr, cp, sc):
    """Pack (A, V, fr, cp, sc) — the arrays of ``ClosedLoop.kernel_data`` — into the array P
    used by every kernel."""
    nz = A.shape[0]
    P = np.zeros((nz + N_EXTRA, max(nz, NSC)))
    for i in range(nz):
        for j in range(nz):
            P[i, j] = A[i, j]
    for k in range(NV):
        for j in range(nz):
            P[nz + k, j] = V[k, j]
    for r in range(2):
        for j in range(6):
            P[nz + R_FR + r, j] = fr[r, j]
            P[nz + R_CP + r, j] = cp[r, j]
    for j in range(NSC):
        P[nz + N_EXTRA - 1, j] = sc[j]
    return P


# =============================================================================================
# friction branches (scalar helpers, inlined)
# =============================================================================================
@njit(**_JIT_INLINE)
def _g0(kind, fc, fs, vs):
    """g(0+) of a branch: the limit of the force as |v| → 0."""
    if kind == 0.0:
        return fc
    if kind == 3.0:
        return fs
    if kind == 1.0 or kind == 2.0:
        return fs if vs > 0.0 else fc
    return np.nan   # a kind models.friction.KERNEL_KINDS does not know (ClosedLoop refuses it)


@njit(**_JIT_INLINE)
def _sl0(kind, fc, fs, vs, dl, fv):
    """g'(0+) when finite (δ = 1); else the viscous part only (δ > 1: the shape has slope 0;
    δ < 1 and the square-root law: infinite slope, clamped)."""
    if (kind == 1.0 or kind == 2.0) and vs > 0.0 and dl == 1.0:
        return -(fs - fc) / vs + fv
    return fv


@njit(**_JIT_INLINE)
def _upow(u, dl):
    """u**dl with the common exponents 1 and 2 special-cased (a runtime pow is ~20 ns)."""
    if dl == 2.0:
        return u * u
    if dl == 1.0:
        return u
    return u ** dl


@njit(**_JIT_INLINE)
def _analytic_cont(kind, vs, dl, s):
    """True where the branch formula itself continues analytically to s < 0 (RK stages that
    overshoot the surface): Stribeck shapes with δ = 1 or 2, not too far past the surface."""
    return (kind == 1.0 or kind == 2.0) and vs > 0.0 and (dl == 1.0 or dl == 2.0) \
        and s > -0.5 * vs


@njit(**_JIT)
def _gs(kind, fc, fs, vs, dl, fv, s):
    """g(s) of one branch for s = |v| ≥ 0.  For s < 0 (RK stages past the surface) the analytic
    continuation of the formula where it exists (δ = 1, 2), else the tangent g(0) + g'(0)·s:
    a smooth continuation keeps the step that contains an event accurate (no step-size
    collapse at every event)."""
    if s <= 0.0 and not _analytic_cont(kind, vs, dl, s):
        return _g0(kind, fc, fs, vs) + _sl0(kind, fc, fs, vs, dl, fv) * s
    if kind == 0.0:
        return fc + fv * s
    if kind == 3.0:
        return fs - fc * np.sqrt(s) + fv * s
    if vs <= 0.0:
        return fc + fv * s
    ud = _upow(s / vs, dl)
    if kind == 1.0:
        return fc + (fs - fc) * np.exp(-ud) + fv * s
    if kind == 2.0:
        return fc + (fs - fc) / (1.0 + ud) + fv * s
    return np.nan   # a kind models.friction.KERNEL_KINDS does not know (ClosedLoop refuses it)


@njit(**_JIT)
def _gsl(kind, fc, fs, vs, dl, fv, s):
    """dg/ds of one branch (s > 0); the slope of the continuation for s ≤ 0."""
    if s <= 0.0:
        if not _analytic_cont(kind, vs, dl, s):
            return _sl0(kind, fc, fs, vs, dl, fv)
        u = s / vs
        if dl == 1.0:
            ud = u
            du = 1.0 / vs
        else:
            ud = u * u
            du = 2.0 * u / vs
        if kind == 1.0:
            return -(fs - fc) * du * np.exp(-ud) + fv
        return -(fs - fc) * du / ((1.0 + ud) * (1.0 + ud)) + fv
    if kind == 0.0:
        return fv
    if kind == 3.0:
        return -0.5 * fc / np.sqrt(s) + fv
    if vs <= 0.0:
        return fv
    ud = _upow(s / vs, dl)
    if kind == 1.0:
        return -(fs - fc) * dl * ud / s * np.exp(-ud) + fv
    if kind == 2.0:
        return -(fs - fc) * dl * ud / s / ((1.0 + ud) * (1.0 + ud)) + fv
    return np.nan   # a kind models.friction.KERNEL_KINDS does not know (ClosedLoop refuses it)


@njit(**_JIT)
def branch_g0(L, r):
    """g(0+) of row r of a (2, 6) law array."""
    return _g0(L[r, KIND], L[r, FC], L[r, FS], L[r, VS])


@njit(**_JIT)
def branch_g(L, r, s):
    """g(s) of row r of a (2, 6) law array (see ``_gs``)."""
    return _gs(L[r, 0], L[r, 1], L[r, 2], L[r, 3], L[r, 4], L[r, 5], s)


@njit(**_JIT)
def branch_slope(L, r, s):
    """dg/ds of row r of a (2, 6) law array (see ``_gsl``)."""
    return _gsl(L[r, 0], L[r, 1], L[r, 2], L[r, 3], L[r, 4], L[r, 5], s)


@njit(**_JIT)
def law_force(L, v):
    """Signed force of a (2, 6) law for v ≠ 0 (0 at v = 0)."""
    if v > 0.0:
        return branch_g(L, 0, v)
    if v < 0.0:
        return -branch_g(L, 1, -v)
    return 0.0


@njit(**_JIT)
def _gP(P, row, s):
    return _gs(P[row, 0], P[row, 1], P[row, 2], P[row, 3], P[row, 4], P[row, 5], s)


@njit(**_JIT)
def _gslP(P, row, s):
    return _gsl(P[row, 0], P[row, 1], P[row, 2], P[row, 3], P[row, 4], P[row, 5], s)


@njit(**_JIT)
def net_branch_slope(fm, v, P):
    """dF/dv in slip mode fm."""
    nz = P.shape[0] - N_EXTRA
    rs = P.shape[0] - 1
    r = 0 if fm == SLIP_POS else 1
    a = v if fm == SLIP_POS else -v
    f = _gslP(P, nz + R_FR + r, a)
    if P[rs, SC_MERGED] != 0.0:
        f -= P[rs, SC_S] * _gslP(P, nz + R_CP + r, a)
    return f


# =============================================================================================
# small linear algebra
# =============================================================================================
@njit(**_JIT)
def _dot(a, z):
    acc = 0.0
    for i in range(a.shape[0]):
        acc += a[i] * z[i]
    return acc


@njit(**_JIT)
def _vd(P, k, z):
    """(vector k)·z over the first nz entries of z."""
    nz = P.shape[0] - N_EXTRA
    acc = 0.0
    for i in range(nz):
        acc += P[nz + k, i] * z[i]
    return acc


# =============================================================================================
# forces, fields, Jacobians per mode
# =============================================================================================
@njit(**_JIT)
def projections(z, P):
    """The five linear functionals every mode decision needs: v = c·z, w = g·z, h·z, c·A z and
    g·A z."""
    nz = P.shape[0] - N_EXTRA
    v = 0.0
    w = 0.0
    hz = 0.0
    cAz = 0.0
    gAz = 0.0
    for i in range(nz):
        zi = z[i]
        v += P[nz + VC, i] * zi
        w += P[nz + VG, i] * zi
        hz += P[nz + VH, i] * zi
        cAz += P[nz + VCA, i] * zi
        gAz += P[nz + VGA, i] * zi
    return v, w, hz, cAz, gAz


@njit(**_JIT)
def forces_s(fm, cm, v, w, hz, cAz, gAz, P):
    """(F, Fh) in mode (fm, cm) from the projections (see :func:`forces`)."""
    nz = P.shape[0] - N_EXTRA
    rs = P.shape[0] - 1
    kF = fm == SLIP_POS or fm == SLIP_NEG
    s = P[rs, SC_S]
    F = 0.0
    if kF:
        r = 0 if fm == SLIP_POS else 1
        sg = 1.0 if fm == SLIP_POS else -1.0
        a = sg * v
        q = nz + R_FR + r
        F = _gs(P[q, 0], P[q, 1], P[q, 2], P[q, 3], P[q, 4], P[q, 5], a)
        if P[rs, SC_MERGED] != 0.0:
            q = nz + R_CP + r
            F -= s * _gs(P[q, 0], P[q, 1], P[q, 2], P[q, 3], P[q, 4], P[q, 5], a)
        F *= sg
    kH = True
    Fh = 0.0
    if cm == COMP_POS or cm == COMP_NEG:
        r = 0 if cm == COMP_POS else 1
        sg = 1.0 if cm == COMP_POS else -1.0
        q = nz + R_CP + r
        Fh = sg * s * _gs(P[q, 0], P[q, 1], P[q, 2], P[q, 3], P[q, 4], P[q, 5], sg * w)
    elif cm == COMP_ZERO:
        if P[rs, SC_GD] != 0.0:
            kH = False
        else:
            Fh = s * min(max(hz, P[rs, SC_CPLO]), P[rs, SC_CPHI])
    if kF and kH:
        return F, Fh
    cb = P[rs, SC_CB]
    cd = P[rs, SC_CD]
    gb = P[rs, SC_GB]
    gd = P[rs, SC_GD]
    if kH:
        return (cAz + cd * Fh) / cb, Fh
    if kF:
        return F, (gb * F - gAz) / gd
    det = -cb * gd + cd * gb
    if abs(det) <= 1e-12 * (abs(cb * gd) + abs(cd * gb)):
        # dependent constraints (c·ż = 0 and g·ż = 0 are one condition, e.g. w = v at rest):
        # only c·b F − c·d Fh = c·A z is fixed; the friction takes what its stick interval
        # allows and the compensation the rest (c·d ≠ 0 here since g·d ≠ 0)
        F = min(max(cAz / cb, P[rs, SC_LO]), P[rs, SC_HI])
        return F, (cb * F - cAz) / cd
    return (-gd * cAz + cd * gAz) / det, (cb * gAz - gb * cAz) / det


@njit(**_JIT)
def forces(z, fm, cm, P):
    """(F, Fh) in mode (fm, cm): F the friction force, Fh = s·F̂ the compensation term.

    Unknown values (stick: F; sliding on w = 0 with g·d ≠ 0: Fh) follow from the constraints
    c·ż = 0 and g·ż = 0 (Filippov's equivalent values; F in stick is the thesis's Fex)."""
    v, w, hz, cAz, gAz = projections(z, P)
    return forces_s(fm, cm, v, w, hz, cAz, gAz, P)


@njit(**_JIT)
def field_from(z, F, Fh, P, out):
    """out = A z − b F + d Fh."""
    nz = P.shape[0] - N_EXTRA
    for i in range(nz):
        acc = 0.0
        for j in range(nz):
            acc += P[i, j] * z[j]
        out[i] = acc - P[nz + VB, i] * F + P[nz + VD, i] * Fh


@njit(**_JIT)
def field(z, fm, cm, P, out):
    F, Fh = forces(z, fm, cm, P)
    field_from(z, F, Fh, P, out)


@njit(**_JIT)
def grad_rows(z, fm, cm, P, W):
    """Gradients of F (W[0]) and Fh (W[1]) with respect to z in mode (fm, cm)."""
    nz = P.shape[0] - N_EXTRA
    rs = P.shape[0] - 1
    for i in range(nz):
        W[0, i] = 0.0
        W[1, i] = 0.0
    kF = fm == SLIP_POS or fm == SLIP_NEG
    if kF:
        sl = net_branch_slope(fm, _vd(P, VC, z), P)
        for i in range(nz):
            W[0, i] = sl * P[nz + VC, i]
    s = P[rs, SC_S]
    kH = True
    if cm == COMP_POS:
        sl = s * _gslP(P, nz + R_CP, _vd(P, VG, z))
        for i in range(nz):
            W[1, i] = sl * P[nz + VG, i]
    elif cm == COMP_NEG:
        sl = s * _gslP(P, nz + R_CP + 1, -_vd(P, VG, z))
        for i in range(nz):
            W[1, i] = sl * P[nz + VG, i]
    elif cm == COMP_ZERO:
        if P[rs, SC_GD] != 0.0:
            kH = False
        else:
            hz = _vd(P, VH, z)
            if P[rs, SC_CPLO] < hz < P[rs, SC_CPHI]:
                for i in range(nz):
                    W[1, i] = s * P[nz + VH, i]
    if kF and kH:
        return
    cb = P[rs, SC_CB]
    cd = P[rs, SC_CD]
    gb = P[rs, SC_GB]
    gd = P[rs, SC_GD]
    if kH:
        for i in range(nz):
            W[0, i] = (P[nz + VCA, i] + cd * W[1, i]) / cb
        return
    if kF:
        for i in range(nz):
            W[1, i] = (gb * W[0, i] - P[nz + VGA, i]) / gd
        return
    det = -cb * gd + cd * gb
    if abs(det) <= 1e-12 * (abs(cb * gd) + abs(cd * gb)):
        # dependent constraints: the split of :func:`forces_s` (F clipped to the stick interval)
        Fs = _vd(P, VCA, z) / cb
        inside = P[rs, SC_LO] < Fs < P[rs, SC_HI]
        for i in range(nz):
            W[0, i] = P[nz + VCA, i] / cb if inside else 0.0
            W[1, i] = (cb * W[0, i] - P[nz + VCA, i]) / cd
        return
    for i in range(nz):
        W[0, i] = (-gd * P[nz + VCA, i] + cd * P[nz + VGA, i]) / det
        W[1, i] = (cb * P[nz + VGA, i] - gb * P[nz + VCA, i]) / det


@njit(**_JIT)
def jacobian(z, fm, cm, P, W):
    """W[2:] = ∂ż/∂z = A − b·∇F + d·∇Fh in mode (fm, cm) (stick: the projected field);
    W[0], W[1] = ∇F, ∇Fh.  W has shape (nz + 2, nz)."""
    grad_rows(z, fm, cm, P, W)
    nz = P.shape[0] - N_EXTRA
    for i in range(nz):
        for j in range(nz):
            W[2 + i, j] = P[i, j] - P[nz + VB, i] * W[0, j] + P[nz + VD, i] * W[1, j]


# --- regularisations --------------------------------------------------------------------------
@njit(**_JIT)
def _netg(P, nz, rs, r, a):
    """Net branch g of row r at a (friction minus s·compensation when merged)."""
    q = nz + R_FR + r
    f = _gs(P[q, 0], P[q, 1], P[q, 2], P[q, 3], P[q, 4], P[q, 5], a)
    if P[rs, SC_MERGED] != 0.0:
        q = nz + R_CP + r
        f -= P[rs, SC_S] * _gs(P[q, 0], P[q, 1], P[q, 2], P[q, 3], P[q, 4], P[q, 5], a)
    return f


@njit(**_JIT)
def reg_core(v, w, hz, cAz, P):
    """(F, Fh, fm label, cm label) of the switch model [4.3] or the arctan law [2.11] from the
    projections v, w, h·z, c·A z.

    The compensation term is the discontinuous law itself (sign of w, clip(h·z) at w = 0),
    integrated through its jump as the thesis does; only the plant friction is regularised."""
    nz = P.shape[0] - N_EXTRA
    rs = P.shape[0] - 1
    s = P[rs, SC_S]
    cm = COMP_NONE
    Fh = 0.0
    if P[rs, SC_HASCOMP] != 0.0:
        if w > 0.0:
            cm = COMP_POS
            q = nz + R_CP
            Fh = s * _gs(P[q, 0], P[q, 1], P[q, 2], P[q, 3], P[q, 4], P[q, 5], w)
        elif w < 0.0:
            cm = COMP_NEG
            q = nz + R_CP + 1
            Fh = -s * _gs(P[q, 0], P[q, 1], P[q, 2], P[q, 3], P[q, 4], P[q, 5], -w)
        else:
            cm = COMP_ZERO
            Fh = s * min(max(hz, P[rs, SC_CPLO]), P[rs, SC_CPHI])
    if P[rs, SC_METHOD] == METHOD_ARCTAN:
        if v >= 0.0:
            G = _netg(P, nz, rs, 0, v)
        else:
            G = _netg(P, nz, rs, 1, -v)
        F = G * (2.0 / np.pi) * np.arctan(P[rs, SC_EPS] * v)
        fm = SLIP_POS if v > 0.0 else (SLIP_NEG if v < 0.0 else STICK)
        return F, Fh, fm, cm
    # switch model
    eta = P[rs, SC_ETA]
    if v > eta:
        return _netg(P, nz, rs, 0, v), Fh, SLIP_POS, cm
    if v < -eta:
        return -_netg(P, nz, rs, 1, -v), Fh, SLIP_NEG, cm
    cb = P[rs, SC_CB]
    Feq = (cAz + P[rs, SC_CD] * Fh) / cb
    lo = P[rs, SC_LO]
    hi = P[rs, SC_HI]
    if P[rs, SC_REPULSIVE] != 0.0:
        # repulsive rest set (S6, s > 1): no stuck phase; the band interpolates linearly between
        # the branch values at ±η (negative damping), so the model cannot rest on it.
        fp = _netg(P, nz, rs, 0, eta)
        fmn = -_netg(P, nz, rs, 1, eta)
        F = fmn + (fp - fmn) * (v + eta) / (2.0 * eta)
        fm = SLIP_POS if v > 0.0 else (SLIP_NEG if v < 0.0 else STICK)
        return F, Fh, fm, cm
    if lo <= Feq <= hi:
        return Feq + P[rs, SC_KAPPA] * v / cb, Fh, STICK, cm
    if Feq > hi:
        return hi, Fh, SLIP_POS, cm
    return lo, Fh, SLIP_NEG, cm


@njit(**_JIT)
def reg_forces(z, P):
    """(F, Fh, fm label, cm label) of the regularised laws at the state z (see reg_core)."""
    v, w, hz, cAz, _ = projections(z, P)
    return reg_core(v, w, hz, cAz, P)


@njit(**_JIT)
def rhs_reg(y, P, out):
    """The field of the switch / arctan model (flat, for the DP stages)."""
    nz = P.shape[0] - N_EXTRA
    v = 0.0
    w = 0.0
    hz = 0.0
    cAz = 0.0
    for i in range(nz):
        yi = y[i]
        v += P[nz + VC, i] * yi
        w += P[nz + VG, i] * yi
        hz += P[nz + VH, i] * yi
        cAz += P[nz + VCA, i] * yi
    F, Fh, _, _ = reg_core(v, w, hz, cAz, P)
    for i in range(nz):
        acc = 0.0
        for j in range(nz):
            acc += P[i, j] * y[j]
        out[i] = acc - P[nz + VB, i] * F + P[nz + VD, i] * Fh


# =============================================================================================
# right-hand side of the (augmented) ODE
# =============================================================================================
@njit(**_JIT)
def _variational(y, fm, cm, P, out, W):
    """out[nz:] = Df(z)·Φ (Φ row-major in y[nz:])."""
    nz = P.shape[0] - N_EXTRA
    jacobian(y, fm, cm, P, W)
    for i in range(nz):
        for j in range(nz):
            acc = 0.0
            for k in range(nz):
                acc += W[2 + i, k] * y[nz + k * nz + j]
            out[nz + i * nz + j] = acc


@njit(**_JIT)
def rhs_slip(y, fm, cm, P, out):
    """Fast path of :func:`rhs` for the common modes (slip±, comp none/±, no sensitivity):
    the same field as ``forces_s`` + ``field_from`` with only the two projections it needs, kept
    small so that the compiler inlines it into the DP stages (≈ 2× faster per evaluation)."""
    nz = P.shape[0] - N_EXTRA
    rs = P.shape[0] - 1
    v = 0.0
    w = 0.0
    for i in range(nz):
        v += P[nz + VC, i] * y[i]
        w += P[nz + VG, i] * y[i]
    s = P[rs, SC_S]
    r = 0 if fm == SLIP_POS else 1
    sg = 1.0 if fm == SLIP_POS else -1.0
    a = sg * v
    q = nz + R_FR + r
    F = _gs(P[q, 0], P[q, 1], P[q, 2], P[q, 3], P[q, 4], P[q, 5], a)
    if P[rs, SC_MERGED] != 0.0:
        q = nz + R_CP + r
        F -= s * _gs(P[q, 0], P[q, 1], P[q, 2], P[q, 3], P[q, 4], P[q, 5], a)
    F *= sg
    Fh = 0.0
    if cm == COMP_POS or cm == COMP_NEG:
        r = 0 if cm == COMP_POS else 1
        sg = 1.0 if cm == COMP_POS else -1.0
        q = nz + R_CP + r
        Fh = sg * s * _gs(P[q, 0], P[q, 1], P[q, 2], P[q, 3], P[q, 4], P[q, 5], sg * w)
    for i in range(nz):
        acc = 0.0
        for j in range(nz):
            acc += P[i, j] * y[j]
        out[i] = acc - P[nz + VB, i] * F + P[nz + VD, i] * Fh


@njit(**_JIT)
def rhs(y, fm, cm, sens, P, out, W):
    """out = f(y): the state field in mode (fm, cm) and, with sens, Φ' = Df·Φ (row-major).

    ``sens`` (here and in the loop) is ``None`` or a bool.  ``None`` means the exact method
    without sensitivity, the common run: the branches of the variational equation, the
    saltation update and the regularised (switch/arctan) fields are then pruned before typing,
    so such a run never compiles them; they compile on the first run that needs them (a bool:
    sensitivity as given, the method from P)."""
    nz = P.shape[0] - N_EXTRA
    if sens is None or P[P.shape[0] - 1, SC_METHOD] == METHOD_EXACT:
        v, w, hz, cAz, gAz = projections(y, P)
        F, Fh = forces_s(fm, cm, v, w, hz, cAz, gAz, P)
    else:
        F, Fh, _, _ = reg_forces(y, P)
    for i in range(nz):
        acc = 0.0
        for j in range(nz):
            acc += P[i, j] * y[j]
        out[i] = acc - P[nz + VB, i] * F + P[nz + VD, i] * Fh
    if sens is not None and sens:
        _variational(y, fm, cm, P, out, W)


# =============================================================================================
# guards
# =============================================================================================
@njit(**_JIT)
def rest_margins(F, lo, hi):
    """The exact rest inequality lo ≤ F ≤ hi as two margins ``(F − hi, lo − F)``: the contact
    can stay at rest iff both are ≤ 0 (the body sticks while |Fex| ≤ Fs [2.5], [3.2]; a Filippov
    sliding value stays in the closed hull, SPEC §2, App. A.2).  Scalars or arrays (the
    equilibrium-set bound, :func:`workbench.verify.equilibria.sets._inclusion_intervals`).  The
    simulator's hold rule is the same inequality widened by the band tolR (:func:`hold_margins`:
    what the integration resolves in F), so the simulator and the bound disagree about a rest
    point only within that resolution."""
    return F - hi, lo - F


@njit(**_JIT)
def guards_s(fm, cm, v, w, hz, cAz, gAz, P, out):
    """Switching functions of mode (fm, cm) from the projections; inactive ones are −1."""
    rs = P.shape[0] - 1
    for i in range(NG):
        out[i] = -1.0
    vtol = P[rs, SC_VTOL]
    if fm == SLIP_POS:
        out[G_V] = -v - vtol
    elif fm == SLIP_NEG:
        out[G_V] = v - vtol
    if cm == COMP_POS:
        out[G_W] = -w - vtol
    elif cm == COMP_NEG:
        out[G_W] = w - vtol
    if fm == STICK or fm == REST_REPULSIVE or cm == COMP_ZERO:
        F, Fh = forces_s(fm, cm, v, w, hz, cAz, gAz, P)
        # leaving a held value (stick; sliding on w = 0): the margins of the one hold rule
        # (:func:`hold_margins`, the rest band tolR), the same test that let it be held
        if fm == STICK or fm == REST_REPULSIVE:
            up, down = hold_margins(F, P[rs, SC_LO], P[rs, SC_HI], P[rs, SC_TOLR])
            out[G_FHI] = up
            out[G_FLO] = down
        if cm == COMP_ZERO:
            if P[rs, SC_GD] != 0.0:
                up, down = hold_margins(Fh / P[rs, SC_S], P[rs, SC_CHLO], P[rs, SC_CHHI],
                                        P[rs, SC_TOLRH])
                out[G_HHI] = up
                out[G_HLO] = down
            else:
                out[G_HHI] = w - P[rs, SC_WTOL]
                out[G_HLO] = -w - P[rs, SC_WTOL]


@njit(**_JIT)
def guards(z, fm, cm, P, out):
    """Switching functions of mode (fm, cm) at the state z; inactive ones are −1."""
    v, w, hz, cAz, gAz = projections(z, P)
    guards_s(fm, cm, v, w, hz, cAz, gAz, P, out)


@njit(**_JIT)
def dense_proj(rc, P, pc):
    """pc[f, k] = (functional f)·rc[k] for the five functionals of :func:`projections`: the
    dense output of v, w, h·z, c·A z, g·A z as scalar quartics in θ."""
    nz = P.shape[0] - N_EXTRA
    for k in range(5):
        a0 = 0.0
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        a4 = 0.0
        for i in range(nz):
            x = rc[k, i]
            a0 += P[nz + VC, i] * x
            a1 += P[nz + VG, i] * x
            a2 += P[nz + VH, i] * x
            a3 += P[nz + VCA, i] * x
            a4 += P[nz + VGA, i] * x
        pc[0, k] = a0
        pc[1, k] = a1
        pc[2, k] = a2
        pc[3, k] = a3
        pc[4, k] = a4


@njit(**_JIT)
def _q(pc, f, th, t1):
    return pc[f, 0] + th * (pc[f, 1] + t1 * (pc[f, 2] + th * (pc[f, 3] + t1 * pc[f, 4])))


@njit(**_JIT)
def guards_at(pc, th, fm, cm, P, out):
    """Guards of mode (fm, cm) on the dense output at θ (from the projected quartics)."""
    t1 = 1.0 - th
    guards_s(fm, cm, _q(pc, 0, th, t1), _q(pc, 1, th, t1), _q(pc, 2, th, t1),
             _q(pc, 3, th, t1), _q(pc, 4, th, t1), P, out)


@njit(**_JIT)
def _guard1(j, pc, th, fm, cm, P, gbuf):
    guards_at(pc, th, fm, cm, P, gbuf)
    return gbuf[j]


# =============================================================================================
# classification at a point (initial state, Zeno resolution)
# =============================================================================================
@njit(**_JIT)
def classify_friction(z, cm, P):
    """Friction mode of a state, by the rule of an arrival on v = 0 (:func:`handle_event`), so
    that a start takes the mode the event loop would hold it in and no event happens at t = 0:
    by the sign of v off the surface (|v| > vtol, the guard offset: the guards fire only past
    it); on it (|v| ≤ vtol) stick when the equivalent force F_eq may be held (:func:`may_hold`,
    the band tolR of the exit guards), else slip towards the violated bound.  A repulsive stick
    interval (S6) decides on v = 0 exactly: REST_REPULSIVE inside it, the side of the violated
    bound outside."""
    rs = P.shape[0] - 1
    v = _vd(P, VC, z)
    lo = P[rs, SC_LO]
    hi = P[rs, SC_HI]
    if P[rs, SC_REPULSIVE] != 0.0:
        if v > 0.0:
            return SLIP_POS
        if v < 0.0:
            return SLIP_NEG
        F, _ = forces(z, STICK, cm, P)
        if F > hi:
            return SLIP_POS
        if F < lo:
            return SLIP_NEG
        return REST_REPULSIVE
    if v > P[rs, SC_VTOL]:
        return SLIP_POS
    if v < -P[rs, SC_VTOL]:
        return SLIP_NEG
    F, _ = forces(z, STICK, cm, P)
    if may_hold(F, lo, hi, P[rs, SC_TOLR], P[rs, SC_CB]):
        return STICK
    up, _ = hold_margins(F, lo, hi, P[rs, SC_TOLR])
    return SLIP_POS if up > 0.0 else SLIP_NEG


@njit(**_JIT)
def _wdot_pair(z, fm, P, tmp):
    """(ẇ with the comp⁺ value at w = 0, ẇ with the comp⁻ value)."""
    field(z, fm, COMP_POS, P, tmp)
    wp = _vd(P, VG, tmp)
    field(z, fm, COMP_NEG, P, tmp)
    wm = _vd(P, VG, tmp)
    return wp, wm


@njit(**_JIT)
def classify_comp(z, fm, P):
    """Compensation mode of a state, by the rules of an arrival on w = 0 (:func:`handle_event`);
    returns (cm, repulsive flag).  Off the surface (|w| > vtol) the side of w.  On it: with
    g·d = 0 held (COMP_ZERO, F̂ = clip(h·z) [6.11]) when the state rests there
    (:func:`rests_on_surface`), else the side ẇ points to; with g·d ≠ 0 sliding when the
    equivalent value F̂_eq may be held (:func:`may_hold` against the hull of the law's limits,
    m = −g·d), else the side both one-sided derivatives ẇ± point to; where they point away from
    each other (a repulsive surface, flagged) the side w lies on (w = 0: the + side), as the
    unit encoding's enumeration."""
    rs = P.shape[0] - 1
    nz = P.shape[0] - N_EXTRA
    if P[rs, SC_HASCOMP] == 0.0:
        return COMP_NONE, False
    w = _vd(P, VG, z)
    if w > P[rs, SC_VTOL]:
        return COMP_POS, False
    if w < -P[rs, SC_VTOL]:
        return COMP_NEG, False
    tmp = np.empty(nz)
    wp, wm = _wdot_pair(z, fm, P, tmp)
    gd = P[rs, SC_GD]
    if gd == 0.0:
        wd = 0.5 * (wp + wm)
        if rests_on_surface(wd, P[rs, SC_WTOL], rest_scale(P, nz)):
            return COMP_ZERO, False
        if wd > 0.0:
            return COMP_POS, False
        if wd < 0.0:
            return COMP_NEG, False
        return COMP_ZERO, False
    _, Fh = forces(z, fm, COMP_ZERO, P)
    if may_hold(Fh / P[rs, SC_S], P[rs, SC_CHLO], P[rs, SC_CHHI], P[rs, SC_TOLRH], -gd):
        return COMP_ZERO, False
    if wp > 0.0 and wm > 0.0:
        return COMP_POS, False
    if wp < 0.0 and wm < 0.0:
        return COMP_NEG, False
    if wp <= 0.0 and wm >= 0.0:
        return COMP_ZERO, False
    return (COMP_NEG if w < 0.0 else COMP_POS), True   # repulsive on w = 0: the side w lies on


@njit(**_JIT)
def initial_modes_p(z, P):
    """(fm, cm, friction repulsive flag, comp repulsive flag) of an initial state (exact method):
    :func:`classify_friction` and :func:`classify_comp`, each with the other's mode, twice."""
    rs = P.shape[0] - 1
    v = _vd(P, VC, z)
    vtol = P[rs, SC_VTOL] if P[rs, SC_REPULSIVE] == 0.0 else 0.0
    fm = SLIP_POS if v > vtol else (SLIP_NEG if v < -vtol else STICK)
    cm, crep = classify_comp(z, fm, P)
    fm = classify_friction(z, cm, P)
    cm, crep = classify_comp(z, fm, P)
    fm = classify_friction(z, cm, P)
    return fm, cm, fm == REST_REPULSIVE, crep


# =============================================================================================
# event handling (the Filippov rules)
# =============================================================================================
@njit(**_JIT)
def _record(t, kind, z, code_from, code_to, E_t, E_kind, E_z, E_from, E_to, n_ev):
    E_t[n_ev] = t
    E_kind[n_ev] = kind
    for i in range(E_z.shape[1]):
        E_z[n_ev, i] = z[i]
    E_from[n_ev] = code_from
    E_to[n_ev] = code_to
    return n_ev + 1


@njit(**_JIT)
def _project(z, P, ivec, irow, denom):
    """z ← z − (vector ivec)·((vector irow)·z)/denom: back onto the surface (vector irow)·z = 0."""
    nz = P.shape[0] - N_EXTRA
    r = _vd(P, irow, z) / denom
    for i in range(nz):
        z[i] -= P[nz + ivec, i] * r


@njit(**_JIT)
def _normal_rows(z, fm, cm, sens, P, W):
    """:func:`grad_rows` where only the saltation update needs them (the surface normal of a
    guard on F or F̂): with ``sens`` None it is pruned, and W is left as it is."""
    if sens is not None and sens:
        grad_rows(z, fm, cm, P, W)


@njit(**_JIT)
def handle_event(gid, t, y, fm, cm, sens, P, E_t, E_kind, E_z, E_from, E_to, n_ev):
    """Apply the Filippov transition rule for guard ``gid`` at the state y (on the surface).

    Returns (fm, cm, n_ev).  The one-contact form of the unit rules of ``_units.handle``: every
    hold is decided by :func:`may_hold`, every exit by the guards' margins of the same test
    (:func:`hold_margins`), the rest on w = 0 by :func:`rests_on_surface`
    (``tests/verify/simulation/test_one_handler.py`` runs both encodings side by side).  Rules
    (lo, hi: stick interval, tolR: its round-off band, tol: the force tolerance tolF of the
    repulsive interval):

    * v = 0 reached in slip±: project v = 0; with the equivalent force F_eq (force keeping v̇ = 0)
      attracting stick (slip_to_stick) when it may be held (:func:`may_hold`: within
      [lo − tolR, hi + tolR]), else F_eq > hi + tolR → slip⁺, F_eq < lo − tolR → slip⁻ (a
      transversal crossing, or a graze if it is the current side).  For a repulsive
      interval (both one-sided fields point away) a state inside cannot be reached
      transversally: it is a touch of the repulsive surface, reported as ``repulsive`` and
      continued on the arrival side, except at the end of the interval the trajectory comes
      from (|F_eq − bound| ≤ tol: the one-sided field of the arrival side vanishes there) where
      it comes to rest — the extremal equilibria of S6 [7.12].
    * F_eq leaves the stick interval: slip in the direction of the violated bound.
    * w = 0 reached in comp±: when g·d = 0 (S3, S5: F̂ does not enter ẇ) the field is continuous
      across w = 0 and the arrival is a crossing (comp_crossing) unless the state rests on
      w = 0 (:func:`rests_on_surface`: comp_slide, F̂ held at clip(h·z) [6.11]).  Otherwise
      sliding on w = 0 (comp_slide) when F̂_eq may be held (:func:`may_hold` against the hull
      of the comp law's limits, m = −g·d), else with ẇ± (the one-sided derivatives with the
      comp⁺/comp⁻ values): both of one sign → that side (comp_crossing, or a graze);
      ẇ⁺ > 0 > ẇ⁻ → repulsive, continued on the arrival side.  When F̂ jumps while stuck,
      F_eq jumps too: stick is re-checked at once by :func:`may_hold` (stick_to_slip).
    * F̂_eq of the w = 0 sliding leaves the hull of the comp law's limits: comp_release.

    With sens the saltation matrix S = I + (f⁺ − f⁻)∇φᵀ/(∇φᵀf⁻) of the triggering guard φ
    (f⁻ old mode, f⁺ final mode, both at the event point) multiplies Φ.
    """
    nz = P.shape[0] - N_EXTRA
    rs = P.shape[0] - 1
    z = y
    fm0 = fm
    cm0 = cm
    code0 = 10 * fm0 + cm0
    lo = P[rs, SC_LO]
    hi = P[rs, SC_HI]
    tol = P[rs, SC_TOLF]
    tolr = P[rs, SC_TOLR]
    gd = P[rs, SC_GD]
    nrm = np.zeros(nz)
    W = np.empty((nz + 2, nz))
    if gid == G_V:
        _project(z, P, VB, VC, P[rs, SC_CB])
        for i in range(nz):
            nrm[i] = P[nz + VC, i]
        F, _ = forces(z, STICK, cm0, P)
        new = -1
        if P[rs, SC_REPULSIVE] == 0.0:
            # the one hold rule; not held: slip towards the violated bound (a crossing, or a
            # graze when it is the side the state comes from)
            up, _ = hold_margins(F, lo, hi, tolr)
            if may_hold(F, lo, hi, tolr, P[rs, SC_CB]):
                new = STICK
            elif up > 0.0:
                new = SLIP_POS
            else:
                new = SLIP_NEG
        else:
            side = rest_side(F, lo, hi, tol)
            if side > 0:
                new = SLIP_POS
            elif side < 0:
                new = SLIP_NEG
            elif fm0 == SLIP_NEG and F >= hi - tol:
                new = STICK
            elif fm0 == SLIP_POS and F <= lo + tol:
                new = STICK
        if new == -1:
            n_ev = _record(t, EV_REPULSIVE, z, code0, code0, E_t, E_kind, E_z, E_from, E_to, n_ev)
        elif new == STICK:
            fm = STICK
            n_ev = _record(t, EV_SLIP_TO_STICK, z, code0, 10 * fm + cm, E_t, E_kind, E_z,
                           E_from, E_to, n_ev)
        elif new != fm0:
            fm = new
            n_ev = _record(t, EV_CROSSING, z, code0, 10 * fm + cm, E_t, E_kind, E_z,
                           E_from, E_to, n_ev)
    elif gid == G_FHI or gid == G_FLO:
        _normal_rows(z, fm0, cm0, sens, P, W)
        for i in range(nz):
            nrm[i] = W[0, i]
        fm = SLIP_POS if gid == G_FHI else SLIP_NEG
        n_ev = _record(t, EV_STICK_TO_SLIP, z, code0, 10 * fm + cm, E_t, E_kind, E_z,
                       E_from, E_to, n_ev)
    else:
        if gid == G_W:
            if gd != 0.0:
                _project(z, P, VD, VG, gd)
            for i in range(nz):
                nrm[i] = P[nz + VG, i]
            new = -1
            if gd == 0.0:
                # F̂ does not enter ẇ: the field is continuous across w = 0, an arrival is a
                # transversal crossing (the located state lies just past the surface, by the
                # guard offset, so the mode follows the side the state is on) — unless the
                # state rests on w = 0 to the integration accuracy, |ẇ| ≤ wtol·max(1, ‖A‖∞)
                # (w would take longer than the loop's fastest time scale to leave |w| ≤ wtol):
                # then F̂ is held at clip(h·z) [6.11] instead of flipping on integration noise
                # (the unit encoding's rule, _units "rest on w = 0")
                tmp = np.empty(nz)
                field(z, fm0, cm0, P, tmp)
                wdot = 0.0
                for i in range(nz):
                    wdot += P[nz + VG, i] * tmp[i]
                if rests_on_surface(wdot, P[rs, SC_WTOL], rest_scale(P, nz)):
                    new = COMP_ZERO
                else:
                    new = COMP_NEG if cm0 == COMP_POS else COMP_POS
            else:
                # F̂ enters ẇ: slide on w = 0 when its equivalent value may be held there
                # (:func:`may_hold` with m = −g·d, the unit rule of _units), else the side the
                # one-sided derivatives ẇ± point to; both pointing away: repulsive
                _, Fh = forces(z, fm0, COMP_ZERO, P)
                tmp = np.empty(nz)
                wp, wm = _wdot_pair(z, fm0, P, tmp)
                if may_hold(Fh / P[rs, SC_S], P[rs, SC_CHLO], P[rs, SC_CHHI], P[rs, SC_TOLRH],
                            -gd):
                    new = COMP_ZERO
                elif wp < 0.0 and wm < 0.0:
                    new = COMP_NEG
                elif wp > 0.0 and wm > 0.0:
                    new = COMP_POS
                elif wp <= 0.0 and wm >= 0.0:
                    new = COMP_ZERO
            if new == -1:
                n_ev = _record(t, EV_REPULSIVE, z, code0, code0, E_t, E_kind, E_z, E_from, E_to,
                               n_ev)
            elif new == COMP_ZERO:
                cm = COMP_ZERO
                n_ev = _record(t, EV_COMP_SLIDE, z, code0, 10 * fm + cm, E_t, E_kind, E_z,
                               E_from, E_to, n_ev)
            elif new != cm0:
                cm = new
                n_ev = _record(t, EV_COMP_CROSSING, z, code0, 10 * fm + cm, E_t, E_kind, E_z,
                               E_from, E_to, n_ev)
        else:  # G_HHI / G_HLO: leave w = 0
            if gd != 0.0:
                _normal_rows(z, fm0, cm0, sens, P, W)
                for i in range(nz):
                    nrm[i] = W[1, i]
            else:
                for i in range(nz):
                    nrm[i] = P[nz + VG, i]
            cm = COMP_POS if gid == G_HHI else COMP_NEG
            n_ev = _record(t, EV_COMP_RELEASE, z, code0, 10 * fm + cm, E_t, E_kind, E_z,
                           E_from, E_to, n_ev)
        if cm != cm0 and (fm0 == STICK or fm0 == REST_REPULSIVE):
            F, _ = forces(z, fm0, cm, P)
            if not may_hold(F, lo, hi, tolr, P[rs, SC_CB]):
                up, _ = hold_margins(F, lo, hi, tolr)
                code1 = 10 * fm0 + cm
                fm = SLIP_POS if up > 0.0 else SLIP_NEG
                n_ev = _record(t, EV_STICK_TO_SLIP, z, code1, 10 * fm + cm, E_t, E_kind, E_z,
                               E_from, E_to, n_ev)
    if sens is not None and sens and (fm != fm0 or cm != cm0):
        apply_saltation(y, nrm, fm0, cm0, fm, cm, P)
    return fm, cm, n_ev


@njit(**_JIT)
def apply_saltation(y, nrm, fm0, cm0, fm1, cm1, P):
    """Φ ← (I + (f⁺ − f⁻)nᵀ/(nᵀf⁻))·Φ at the current state (Leine et al. 1998; SPEC §5)."""
    nz = P.shape[0] - N_EXTRA
    fa = np.empty(nz)
    fb = np.empty(nz)
    field(y, fm0, cm0, P, fa)
    field(y, fm1, cm1, P, fb)
    saltation_update(y, nrm, fa, fb)


@njit(**_JIT)
def saltation_update(y, nrm, fa, fb):
    """Φ (row-major in y[nz:], nz = len(nrm)) ← (I + (fb − fa)nᵀ/(nᵀfa))·Φ: the saltation
    matrix of the surface with normal nrm, fa/fb the fields before/after the event."""
    nz = nrm.shape[0]
    den = _dot(nrm, fa)
    if den == 0.0 or not np.isfinite(den):
        return
    r = np.zeros(nz)
    for j in range(nz):
        acc = 0.0
        for k in range(nz):
            acc += nrm[k] * y[nz + k * nz + j]
        r[j] = acc / den
    for i in range(nz):
        df = fb[i] - fa[i]
        for j in range(nz):
            y[nz + i * nz + j] += df * r[j]


# =============================================================================================
# Dormand–Prince 5(4)
# =============================================================================================
@njit(**_JIT)
def _err_norm(y0, y1, e, h, rtol, atol):
    n = y0.shape[0]
    acc = 0.0
    for i in range(n):
        sk = atol + rtol * max(abs(y0[i]), abs(y1[i]))
        q = h * e[i] / sk
        acc += q * q
    return np.sqrt(acc / n)


@njit(**_JIT)
def dense_coeffs(y, yn, k1, k3, k4, k5, k6, k7, h, rc, m):
    """Coefficients of the 4th-order continuous extension for the first m components."""
    for i in range(m):
        ydiff = yn[i] - y[i]
        bspl = h * k1[i] - ydiff
        rc[0, i] = y[i]
        rc[1, i] = ydiff
        rc[2, i] = bspl
        rc[3, i] = ydiff - h * k7[i] - bspl
        rc[4, i] = h * (_D1 * k1[i] + _D3 * k3[i] + _D4 * k4[i] + _D5 * k5[i] + _D6 * k6[i]
                        + _D7 * k7[i])


@njit(**_JIT)
def dense_eval(rc, theta, m, out):
    t1 = 1.0 - theta
    for i in range(m):
        out[i] = rc[0, i] + theta * (rc[1, i] + t1 * (rc[2, i] + theta * (rc[3, i]
                                                                          + t1 * rc[4, i])))


# =============================================================================================
# rules of the event loop shared by both encodings (one contact here, units in _units)
# =============================================================================================
@njit(**_JIT_INLINE)
def illinois(g, args, ta, tb):
    """Root of a guard on the dense output of one step: the θ in (ta, tb] where
    φ(θ) = ``g(θ, args)`` turns positive, given φ(ta) ≤ 0 < φ(tb).

    Regula falsi with the Illinois modification (the retained end's value is halved when the same
    end moves twice), the trial point kept 1e−3 of the bracket inside it so that the bracket
    shrinks on both sides; at most 200 iterations or until the bracket is 8.9e−16·max(1, |tb|)
    wide.  Returns the end on the φ > 0 side, so the located state has left the old mode.
    ``g`` is a compiled function of (θ, args) (``args`` a tuple); every guard of both kernels is
    located by this one function.

    Examples
    --------
    >>> from numba import njit
    >>> g = njit(lambda th, a: th - a[0])
    >>> abs(illinois(g, (0.3,), 0.0, 1.0) - 0.3) < 1e-15
    True
    """
    fa = g(ta, args)
    fb = g(tb, args)
    side = 0
    for _ in range(200):
        if tb - ta <= 8.9e-16 * max(1.0, abs(tb)):
            break
        if fb != fa:
            tm = tb - fb * (tb - ta) / (fb - fa)
        else:
            tm = 0.5 * (ta + tb)
        w = tb - ta
        if not (ta < tm < tb):
            tm = 0.5 * (ta + tb)
        if tm - ta < 1e-3 * w:
            tm = ta + 1e-3 * w
        elif tb - tm < 1e-3 * w:
            tm = tb - 1e-3 * w
        fmv = g(tm, args)
        if fmv > 0.0:
            tb = tm
            fb = fmv
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            ta = tm
            fa = fmv
            if side == -1:
                fb *= 0.5
            side = -1
    return tb


@njit(**_JIT_INLINE)
def detect(gall, gone, args, gv):
    """(guard, θ) of the earliest event on the dense output of one step, or (−1, 0.0).

    The guards are sampled by ``gall(θ, args, gv)`` (all of them into gv) at θ = 1/4, 1/2, 3/4,
    1; at the first sample where one is positive, every positive guard j is located by
    :func:`illinois` on ``gone(θ, (j, args))`` in that quarter, and the earliest root wins.
    Both kernels detect their events by this one function (their guard evaluations differ)."""
    th_prev = 0.0
    for q in range(1, 5):
        th = 0.25 * q
        gall(th, args, gv)
        if first_hit(gv) >= 0:
            best = 2.0
            gid = -1
            for j in range(gv.shape[0]):
                if gv[j] > 0.0:
                    thj = illinois(gone, (j, args), th_prev, th)
                    if thj < best:
                        best = thj
                        gid = j
            return gid, best
        th_prev = th
    return -1, 0.0


@njit(**_JIT_INLINE)
def first_hit(gv):
    """Index of the first positive guard value (the guard that fires), −1 if none."""
    for j in range(gv.shape[0]):
        if gv[j] > 0.0:
            return j
    return -1


# outcomes of :func:`step_control`
STEP_ACCEPT, STEP_REJECT, STEP_NONFINITE = 0, 1, 2


@njit(**_JIT_INLINE)
def step_bounds(t, h, t_end):
    """The step-size rule before a step from t: ``(h, last, hmin, status)``.

    A NaN step size (from a non-finite field at the start) stops the run with ST_NONFINITE,
    never a spin; the step is cut to end exactly at t_end (``last``); a step below
    hmin = 32 ε·max(1, |t|) that is not the last one stops with ST_STEP_UNDERFLOW; otherwise the
    status is ST_CONTINUE."""
    hmin = 32.0 * 2.2e-16 * max(1.0, abs(t))
    if h != h:
        return h, False, hmin, ST_NONFINITE
    last = False
    if h >= t_end - t:
        h = t_end - t
        last = True
    if h < hmin and not last:
        return h, last, hmin, ST_STEP_UNDERFLOW
    return h, last, hmin, ST_CONTINUE


@njit(**_JIT_INLINE)
def step_control(err, h, hmin, hmax):
    """The step-size rule after a step of size h with error norm err: ``(outcome, h, hnew)``.

    A non-finite error (a NaN/inf field in a stage) retries with h/4 (STEP_REJECT) until h falls
    below hmin (STEP_NONFINITE: the run stops); err > 1 retries with h·max(0.2, 0.9 err^−1/5);
    otherwise the step is accepted (STEP_ACCEPT) and hnew = min(h·min(10, max(0.2,
    0.9 err^−1/5)), hmax) is the next proposal (10·h when err = 0)."""
    if not np.isfinite(err):
        h *= 0.25
        if h < hmin:
            return STEP_NONFINITE, h, h
        return STEP_REJECT, h, h
    if err > 1.0:
        return STEP_REJECT, h * max(0.2, 0.9 * err ** -0.2), h
    if err == 0.0:
        fac = 10.0
    else:
        fac = min(10.0, max(0.2, 0.9 * err ** -0.2))
    return STEP_ACCEPT, h, min(h * fac, hmax)


@njit(**_JIT_INLINE)
def step_after_event(hnew, h):
    """The first step after an event inside a step of size h: at most that step (the growth hnew
    was earned by the old mode's field; proposing it for the new one was rejected on ~95 % of
    the first steps after an event), at least 1e−3·h."""
    return max(min(hnew, h), 1e-3 * h)


@njit(**_JIT_INLINE)
def zeno_tick(ring, pos, t, zeno_dt):
    """Enter the handled event number ``pos`` at time t into the ring of the last ZENO_RING event
    times (``ring[:ZENO_RING]``); True when these ZENO_RING events all lie within zeno_dt of t:
    an accumulation (Zeno / chattering)."""
    ring[pos % ZENO_RING] = t
    return pos + 1 >= ZENO_RING and t - ring[(pos + 1) % ZENO_RING] <= zeno_dt


@njit(**_JIT_INLINE)
def zeno_may_resolve(t, t_last, zeno_dt):
    """One resolution per accumulation: a new accumulation within 1000 Zeno windows of the last
    resolution (at t_last) stops the run instead."""
    return t - t_last > 1e3 * zeno_dt


@njit(**_JIT_INLINE)
def rest_side(F, lo, hi, tol):
    """Where an equivalent (holding) force F lies against the rest interval [lo, hi] widened by
    tol: +1 above (F > hi + tol), −1 below (F < lo − tol), 0 within.  The decisions at a
    repulsive stick interval (tol = tolF); the hold rule is :func:`may_hold`."""
    if F > hi + tol:
        return 1
    if F < lo - tol:
        return -1
    return 0


@njit(**_JIT_INLINE)
def hold_margins(F, lo, hi, tol):
    """The one hold rule of a value on its surface, as two margins ``(F − hi − tol, lo − F −
    tol)``: the value may stay held iff both are ≤ 0.  The exit guards of every held value (stick
    on v = 0, sliding on w = 0, held units of both encodings) are these margins, and the hold
    decision on arrival (:func:`may_hold`) is the same test, so a value that was just held is
    never released at the same point (and released, never re-held there).

    The band tol is tolR (``loop._hold_tolerances``): the larger of the round-off of the
    inequality (1e−12·max(|lo|, |hi|)) and what one accepted step may err in the value,
    ‖r·A‖₁/|r·β|·(atol + rtol·|z0|∞) (``loop._value_resolution``; for a friction contact
    ‖c·A‖₁/(c·b)·…).  The sticking condition is the closed inequality |Fex| ≤ Fs [2.5], [3.2]
    and a Filippov sliding value stays in the closed hull (SPEC §2, App. A.2); the simulator can
    decide it only to the accuracy it knows F with.  Why a band at all: near a rest point on the
    end of its interval (F = Fs; e.g. the two-contact stage below its onset of cycling, whose
    held force, evaluated on the integrated state, wanders by ~1e−10 N about Fs) the exact
    inequality releases the contact for a slip of ~1e−15 m and re-sticks it at once, twenty
    times a second for ever, at a state frozen to the integration accuracy; with the band the
    contact rests, as far as the integration can tell.  Why
    no wider: a held force that exceeds its bound by more than the integration resolves must
    slip as the inclusion says (a band of 100·rtol·Fs held the reduced-order loop of §5.5 at a
    point where |u| exceeds Fs⁺ by 5.5e−9 N, off its equilibrium set, a final error of 2.4e−6
    rad).  And why one band for holding and for releasing: a value held within a band that the
    exit guard does not allow is released at the point it was held at, and re-held at the next
    arrival (the stage chattered 40 times a second that way).  With tol = 0 it is the exact
    inequality :func:`rest_margins` of the equilibrium-set bound."""
    return F - hi - tol, lo - F - tol


@njit(**_JIT_INLINE)
def may_hold(F, lo, hi, tol, m):
    """The hold (stick / sliding) decision of a unit that reaches its surface, or whose neighbour
    on the surface changed: it is held there iff its equivalent value F (the value that keeps the
    surface's rate at 0, the thesis's Fex) passes :func:`hold_margins` — the same margins as the
    exit guards, so the hold and the exit never disagree at a point ([2.5], [3.2]; [6.11] for a
    compensation) — **and** its own value pulls the state back onto the surface, m = r·β > 0
    (m = c·b > 0 for a friction contact; −g·d for a compensation whose value enters ẇ).  With
    m ≤ 0 the held value would push the state off the surface: the one-sided fields point away
    from it (repulsive sliding, SPEC §2 and [4.14]–[4.19]: a non-unique Filippov solution that
    the simulator does not choose; the state continues on its side).  A NaN value is held (the
    run's NaN rule stops it at the next step).  Both encodings decide every hold by this
    function (the one-contact :func:`handle_event`, the unit enumeration ``_units._consistent``
    and ``_units.decide``).

    Examples
    --------
    >>> may_hold(0.5, -0.5, 0.5, 5e-13, 1.0), may_hold(0.5 + 1e-12, -0.5, 0.5, 5e-13, 1.0)
    (True, False)
    """
    up, down = hold_margins(F, lo, hi, tol)
    return m > 0.0 and not (up > 0.0 or down > 0.0)


@njit(**_JIT_INLINE)
def rests_on_surface(rdot, band, scale):
    """The rest rule on a surface r·z = 0 whose unit's value does not enter ṙ·z (a compensation
    with g·d = 0): the state rests there to the integration accuracy when |ṙ·z| ≤ band·scale,
    with band what one accepted step may err in r·z and scale = max(1, ‖A‖∞) (r·z would need
    longer than the loop's fastest time scale 1/‖A‖∞ to leave the band); the value is then held
    at clip(h·z) [6.11] instead of flipping on integration noise."""
    return abs(rdot) <= band * scale


@njit(**_JIT)
def rest_scale(A, n):
    """max(1, ‖A[:n, :n]‖∞): the scale of :func:`rests_on_surface`."""
    anorm = 1.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += abs(A[i, j])
        anorm = max(anorm, row)
    return anorm


@njit(**_JIT_INLINE)
def _quart(c0, c1, c2, c3, c4, th):
    t1 = 1.0 - th
    return c0 + th * (c1 + t1 * (c2 + th * (c3 + t1 * c4)))


@njit(**_JIT)
def _guard_lin(th, a):
    """The linear guard sg·q(θ) − off of the scalar quartic q = (c0..c4): a = (c0, …, c4, sg, off)."""
    return a[5] * _quart(a[0], a[1], a[2], a[3], a[4], th) - a[6]


@njit(**_JIT)
def _guards_pc(th, a, gv):
    """All guards of mode (fm, cm) on the projected quartics pc into gv:
    a = (pc, fm, cm, P, gbuf)."""
    guards_at(a[0], th, a[1], a[2], a[3], gv)


@njit(**_JIT)
def _guard_pc(th, a):
    """Guard j of mode (fm, cm) on the projected quartics pc: a = (j, (pc, fm, cm, P, gbuf))."""
    b = a[1]
    return _guard1(a[0], b[0], th, b[1], b[2], b[3], b[4])


@njit(**_JIT)
def _locate_lin(c0, c1, c2, c3, c4, sg, off, ta, tb):
    """:func:`illinois` on the linear guard φ(θ) = sg·q(θ) − off (q the quartic c0..c4): the
    scalar fast path for the guards G_V and G_W."""
    return illinois(_guard_lin, (c0, c1, c2, c3, c4, sg, off), ta, tb)


# =============================================================================================
# the integration loop
# =============================================================================================
@njit(**_JIT)
def _store(t, z, f, code, T_out, Z_out, F_out, M_out, n):
    T_out[n] = t
    for i in range(Z_out.shape[1]):
        Z_out[n, i] = z[i]
        F_out[n, i] = f[i]
    M_out[n] = code
    return n + 1


@njit(**_JIT)
def _label(y, fm, cm, sens, P):
    if sens is None or P[P.shape[0] - 1, SC_METHOD] == METHOD_EXACT:
        return 10 * fm + cm
    _, _, a, b = reg_forces(y, P)
    return 10 * a + b


# =============================================================================================
# the one-contact fast path of the event loop (``_event_loop.run_chunk`` with E_unit None)
# =============================================================================================
@njit(**_JIT_INLINE)
def locate_one(rc, pc, gv, gbuf, fm, cm, P):
    """(guard, θ) of the earliest event of the step whose dense output (state part) is rc, or
    (−1, 0.0): the guards sampled at θ = 1/4, 1/2, 3/4, 1 on the scalar quartics of the
    projections (:func:`dense_proj`).  In the common modes (slip±, compensation none or ±) only
    the linear guards −v, v (G_V) and −w, w (G_W) are active and are located by
    :func:`_locate_lin`; otherwise :func:`detect` on every guard of the mode."""
    nz = P.shape[0] - N_EXTRA
    rs = P.shape[0] - 1
    vtol = P[rs, SC_VTOL]
    dense_proj(rc, P, pc)
    if (fm == SLIP_POS or fm == SLIP_NEG) and cm != COMP_ZERO:
        sv = -1.0 if fm == SLIP_POS else 1.0
        sw = -1.0 if cm == COMP_POS else 1.0
        cw = cm == COMP_POS or cm == COMP_NEG
        th_prev = 0.0
        for q in range(1, 5):
            th = 0.25 * q
            hv = sv * _quart(pc[0, 0], pc[0, 1], pc[0, 2], pc[0, 3], pc[0, 4], th) - vtol > 0.0
            hw = cw and (sw * _quart(pc[1, 0], pc[1, 1], pc[1, 2], pc[1, 3], pc[1, 4], th)
                         - vtol > 0.0)
            if hv or hw:
                gid = -1
                best = 2.0
                if hv:
                    best = _locate_lin(pc[0, 0], pc[0, 1], pc[0, 2], pc[0, 3], pc[0, 4], sv, vtol,
                                       th_prev, th)
                    gid = G_V
                if hw:
                    thw = _locate_lin(pc[1, 0], pc[1, 1], pc[1, 2], pc[1, 3], pc[1, 4], sw, vtol,
                                      th_prev, th)
                    if thw < best:
                        best = thw
                        gid = G_W
                return gid, best
            th_prev = th
        return -1, 0.0
    return _detect_pc(pc, fm, cm, P, gbuf, gv)


@njit(**_JIT)
def _detect_pc(pc, fm, cm, P, gbuf, gv):
    """:func:`detect` on every guard of mode (fm, cm), from the projected quartics pc (compiled
    once, not inlined into the loop: the modes other than slip are the rarer steps)."""
    return detect(_guards_pc, _guard_pc, (pc, fm, cm, P, gbuf), gv)


@njit(**_JIT_INLINE)
def project_rest(y, fm, cm, P):
    """After an accepted step without event: the state back onto the surfaces it is held on
    (v = 0 in stick, w = 0 when sliding on it with g·d ≠ 0), against the drift of the integration."""
    rs = P.shape[0] - 1
    if fm == STICK or fm == REST_REPULSIVE:
        _project(y, P, VB, VC, P[rs, SC_CB])
    if cm == COMP_ZERO and P[rs, SC_GD] != 0.0:
        _project(y, P, VD, VG, P[rs, SC_GD])


@njit(**_JIT)
def zeno_hold(gid, y, fm, cm, P):
    """The Zeno resolution of the one contact after an accumulation of events of guard ``gid``:
    ``(resolved, fm, cm)``.  The rule of the unit encoding's ``_units.zeno_hold_p``: hold the
    surface of the accumulating guard when the held value, on the state projected onto it, may
    be held by the one hold rule (:func:`may_hold`, the band tolR of the exit guards) — on v = 0
    (guards G_V, G_FHI, G_FLO) stick (REST_REPULSIVE inside a repulsive interval), on w = 0
    with g·d ≠ 0 slide (F̂_eq against the hull of the compensation law's limits) — and on w = 0
    with g·d = 0 rest with the value clip(h·z) [6.11] while |w| ≤ wtol (the band of its exit
    guards); a value held with it (the compensation sliding while the contact sticks, or the
    contact stuck while the compensation slides) must pass the hold rule too.  An accumulation of stick-slip becomes a stick only where the force lies in the
    friction cone to what the integration resolves in it; further out the inclusion says the
    contact slips, and its exit guard would release it at the point it was held at.  y is
    projected only when resolved."""
    rs = P.shape[0] - 1
    nz = P.shape[0] - N_EXTRA
    gd = P[rs, SC_GD]
    ytry = y[:nz].copy()
    if gid == G_V or gid == G_FHI or gid == G_FLO:
        _project(ytry, P, VB, VC, P[rs, SC_CB])
        F, Fh = forces(ytry, STICK, cm, P)
        if not (F == F and may_hold(F, P[rs, SC_LO], P[rs, SC_HI], P[rs, SC_TOLR], P[rs, SC_CB])):
            return False, fm, cm
        if cm == COMP_ZERO and gd != 0.0 and not may_hold(
                Fh / P[rs, SC_S], P[rs, SC_CHLO], P[rs, SC_CHHI], P[rs, SC_TOLRH], -gd):
            return False, fm, cm   # the compensation held with it would be released at once
        fm_new = STICK
        if P[rs, SC_REPULSIVE] != 0.0 and P[rs, SC_LO] + P[rs, SC_TOLF] < F \
                < P[rs, SC_HI] - P[rs, SC_TOLF]:
            fm_new = REST_REPULSIVE
        cm_new = cm
    elif gd != 0.0:
        _project(ytry, P, VD, VG, gd)
        F, Fh = forces(ytry, fm, COMP_ZERO, P)
        fh = Fh / P[rs, SC_S]
        if not (fh == fh and may_hold(fh, P[rs, SC_CHLO], P[rs, SC_CHHI], P[rs, SC_TOLRH], -gd)):
            return False, fm, cm
        if (fm == STICK or fm == REST_REPULSIVE) and not may_hold(
                F, P[rs, SC_LO], P[rs, SC_HI], P[rs, SC_TOLR], P[rs, SC_CB]):
            return False, fm, cm   # the contact stuck with it would slip at once
        fm_new = fm
        cm_new = COMP_ZERO
    elif abs(_vd(P, VG, y)) <= P[rs, SC_WTOL]:
        fm_new = fm
        cm_new = COMP_ZERO
    else:
        return False, fm, cm
    for i in range(nz):
        y[i] = ytry[i]
    return True, fm_new, cm_new

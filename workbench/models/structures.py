"""The closed-loop structures S1–S6 (SPEC §3) as types, in one registry.

Hand-written (sympy builds the symbolic matrices). A :class:`Structure` says everything the
rest of the workbench needs to know about one way of closing the loop around a frictional plant
``ẋ = A x + B(u − F(E x))``, ``y = C x``:

* its gains and their shapes (``gains``: key → ``"row_m"`` (1, m), ``"row_n"`` (1, n),
  ``"mat_nm"`` (n, m), ``"mat_pm"`` (p, m) or ``"scalar"``), the gain that holds the compensation scale (``scale``)
  and the scenario defaults for both;
* the length of the observer state (``observer``: ``"n"``, 1 or 0) and the names of the
  closed-loop state;
* its closed loop ``ż = A z − B F(C z) + s D F̂(G z)``, F̂ⱼ(0) = clip(Hⱼ z), of p ≥ 1 friction
  contacts (S1, S2, S3, S5; S4 and S6 one contact), built once (``_linear_loop``) and evaluated
  two ways: symbolically (:meth:`Structure.symbolic`, whose p = 1 case is the 1-contact form
  ``b, c, d, g, h`` that ``workbench.verify.simulation.assemble`` lambdifies into the numeric
  ``ClosedLoop``) and numerically (:meth:`Structure.numeric_loop`, from which the p-contact
  ``ClosedLoop`` and ``workbench.synthesis.lti.closed_loop_ss`` are built);
* its controller in the generic sampled-data form of ``workbench.verify.simulation.sampled``
  (:meth:`Structure.controller`);
* flags the analyses branch on (``compensated``, ``merged``, ``full_observer``,
  ``reduced_order``, ``designable``, ``one_dof``, ``multi_contact``);
* aspects that need a layer above ``models`` (the pipeline's pre-checks, the closed-form
  equilibrium sets of ``workbench.verify.equilibria.sets``) are attached by those layers with
  :func:`register_aspect` and looked up with :meth:`Structure.aspect` — no upward import.

Adding a seventh structure means adding one :class:`Structure` to :data:`STRUCTURES` here
(plus, optionally, registering its closed-form equilibria from ``verify``).

Examples
--------
>>> from workbench.models.structures import STRUCTURES, get_structure
>>> list(STRUCTURES)
['S1', 'S2', 'S3', 'S4', 'S5', 'S6']
>>> s5 = get_structure("S5")
>>> s5.title, s5.scale, dict(s5.gains)
('the SPR design structure (§6.3)', 'scale', {'N': 'row_n', 'L': 'mat_nm', 'k': 'mat_pm', 'scale': 'scalar'})
>>> s5.observer_size(2), s5.designable, get_structure("S6").merged
(2, True, True)
"""
from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, NamedTuple

import numpy as np

from workbench.errors import ScenarioError

__all__ = ["Structure", "SymbolicParts", "LoopMatrices", "STRUCTURES", "get_structure", "register_aspect",
           "GAIN_SHAPES", "rest_gain", "allocation", "compensation_columns"]

#: Shape codes of a gain: (rows, cols) as functions of the plant sizes n (states), m (outputs)
#: and p (friction contacts).
GAIN_SHAPES: dict[str, Callable[[int, int, int], tuple[int, int]]] = {
    "row_m": lambda n, m, p: (1, m),
    "row_n": lambda n, m, p: (1, n),
    "mat_nm": lambda n, m, p: (n, m),
    "mat_pm": lambda n, m, p: (p, m),
    "scalar": lambda n, m, p: (1, 1),
}


class SymbolicParts(NamedTuple):
    """The symbolic closed loop of a structure for p contacts: sympy matrices ``A`` (nz, nz),
    ``b``, ``d`` (nz, p), ``c``, ``g``, ``h`` (p, nz) (the friction columns, the compensation
    columns, the contact velocities, the estimate rows and the rest rows; one contact: p = 1),
    the gain symbols (key → sympy Matrix) and ``merged`` (F̂ evaluated at the true contact
    velocity, S6)."""

    A: Any
    b: Any
    c: Any
    d: Any
    g: Any
    h: Any
    gains: dict[str, Any]
    merged: bool


def _gsym(name: str, rows: int, cols: int) -> Any:
    import sympy as sp

    return sp.Matrix(rows, cols, lambda i, j: sp.Symbol(f"{name}_{i}_{j}", real=True))


# ------------------------------------------------------------------ symbolic closed loops [SPEC §3]
def _one_contact(B: Any, E: Any, Bf: Any, Ef: Any) -> bool:
    """True when (Bf, Ef) is the plant's own 1-contact port (absent, or equal to (B, E))."""
    return Bf is None or (Bf.shape == B.shape and Ef.shape == E.shape and Bf == B and Ef == E)


def _symbolic_reduced_order(A: Any, B: Any, C: Any, E: Any) -> SymbolicParts:
    """S4: reduced-order velocity observer + scaled compensation (§5.3), 1-DOF plant."""
    import sympy as sp

    n1, n2, Lr, Fvo = sp.symbols("n1_0_0 n2_0_0 L_0_0 Fv_obs_0_0", real=True)
    J = 1 / B[1, 0]
    top = sp.Matrix(sp.BlockMatrix([[A, sp.zeros(2, 1)]])) + B * sp.Matrix([[-n1, 0, -n2]])
    obs = sp.Matrix([[-n1 / J, Lr, -Fvo / J - n2 / J - Lr]])
    Acl = sp.Matrix(sp.BlockMatrix([[top], [obs]]))
    b = sp.Matrix([[B[0, 0]], [B[1, 0]], [0]])
    gains = {"n1": sp.Matrix([[n1]]), "n2": sp.Matrix([[n2]]), "L": sp.Matrix([[Lr]]),
             "Fv_obs": sp.Matrix([[Fvo]])}
    return SymbolicParts(Acl, b, sp.Matrix([[0, 1, 0]]), b, sp.Matrix([[0, 0, 1]]), sp.zeros(1, 3),
                         gains, False)


def _symbolic_pd_state(A: Any, B: Any, C: Any, E: Any) -> SymbolicParts:
    """S6: state-feedback PD + αF̂ at the true velocity (merged, §7.2), 1-DOF plant."""
    import sympy as sp

    Kp, Kd = sp.symbols("Kp_0_0 Kd_0_0", real=True)
    return SymbolicParts(A + B * sp.Matrix([[-Kp, -Kd]]), B, E, B, E, sp.zeros(1, 2),
                         {"Kp": sp.Matrix([[Kp]]), "Kd": sp.Matrix([[Kd]])}, True)


# ------------------------------------------------------- controllers in the sampled-data form
#: The parts of ``workbench.verify.simulation.sampled.ControllerForm`` a structure fills in (see there).
ControllerParts = dict


def _empty_controller(m: int) -> ControllerParts:
    return dict(Fo=np.zeros((0, 0)), Gu=np.zeros(0), Gy=np.zeros((0, m)), Nxi=np.zeros(0),
                Dxi=np.zeros((0, 0)), Dy=np.zeros((0, m)), hw=np.zeros(0), gw=np.zeros(0))


def rest_gain(B: np.ndarray, Bf: np.ndarray | None, N: np.ndarray) -> np.ndarray:
    """Rows hⱼ of the compensation values at ŵⱼ = 0: clip(hⱼ·x̂) with h = B_f⁺·B·N (p×n); for
    one contact (``Bf`` None, B_f = B) h = N, the second argument of F̂ in [6.11] (any value in
    the rest interval is admissible, Remark 6.3.1)."""
    N = np.asarray(N, dtype=float).reshape(1, -1)
    if Bf is None:
        return N.copy()
    return np.linalg.pinv(np.asarray(Bf, dtype=float)) @ np.asarray(B, dtype=float).reshape(-1, 1) @ N


def allocation(B: np.ndarray, Bf: np.ndarray) -> np.ndarray:
    """Γ = B⁺B_f (1×p for one input): the share of every contact's compensation the actuator
    applies (:meth:`Structure.numeric_loop`)."""
    G, *_ = np.linalg.lstsq(np.asarray(B, float), np.asarray(Bf, float), rcond=None)
    G[np.abs(G) < 1e-12 * max(1.0, float(np.max(np.abs(G))))] = 0.0
    return G


def compensation_columns(B: np.ndarray, Bf: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Γ, BΓ, BΓ − B_f): the allocation, the compensation the actuator applies to the plant and
    the part it cannot apply, which the observer carries (:meth:`Structure.numeric_loop`; zero
    for one contact)."""
    B = np.asarray(B, float).reshape(np.shape(Bf)[0], -1)
    Gam = allocation(B, Bf)
    BG = B @ Gam
    return Gam, BG, BG - np.asarray(Bf, float)


class LoopMatrices(NamedTuple):
    """The linear part of the closed loop ż = A z − B·F(C z) + s·D·F̂(G z), F̂ⱼ(0) = clip(Hⱼ z)
    of a structure for a numeric plant (:meth:`Structure.numeric_loop`): ``A`` (nz, nz), ``B``
    (nz, p), ``C`` (p, nz) and, for a compensated structure, ``D`` (nz, p), ``G``, ``H``
    (p, nz) (None without compensation)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray | None
    G: np.ndarray | None
    H: np.ndarray | None


class _NumericAlgebra:
    """Numeric evaluation of :func:`_linear_loop`: NumPy arrays, the gains read from a mapping."""

    def __init__(self, st: "Structure", gains: Mapping[str, Any]) -> None:
        self.st, self.values = st, gains

    zeros = staticmethod(lambda r, c: np.zeros((r, c)))
    block = staticmethod(np.block)

    def gain(self, key: str, shape: tuple[int, int]) -> np.ndarray:
        if key not in self.values:
            raise ValueError(f"gains.{key}: missing (structure {self.st.id})")
        g = np.asarray(self.values[key], float)
        if g.size != shape[0] * shape[1]:
            raise ValueError(f"gains.{key}: shape {g.shape}, expected {shape}")
        return g.reshape(shape)

    @staticmethod
    def compensation(B: np.ndarray, Bf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return compensation_columns(B, Bf)[1:]

    rest = staticmethod(rest_gain)


class _SymbolicAlgebra:
    """Symbolic evaluation of :func:`_linear_loop`: sympy matrices, a fresh symbol matrix
    ``key_i_j`` per gain (collected in :attr:`gains`, in the order the loop asks for them).

    ``one`` marks the 1-contact port (B_f, E_f not given: B_f = B), where the allocation is
    Γ = 1 and the rest rows are N; otherwise Γ = (BᵀB)⁻¹BᵀB_f and B_f⁺BN with sympy's
    pseudo-inverse, each entry cancelled (exact, so an entry the numeric :func:`allocation`
    rounds to zero is zero here, and B_f = B gives Γ = 1 again)."""

    def __init__(self, one: bool) -> None:
        self.one, self.gains = one, {}

    @staticmethod
    def zeros(r: int, c: int) -> Any:
        import sympy as sp

        return sp.zeros(r, c)

    @staticmethod
    def block(rows: list[list[Any]]) -> Any:
        import sympy as sp

        return sp.Matrix(sp.BlockMatrix(rows))

    def gain(self, key: str, shape: tuple[int, int]) -> Any:
        self.gains[key] = _gsym(key, *shape)
        return self.gains[key]

    def compensation(self, B: Any, Bf: Any) -> tuple[Any, Any]:
        import sympy as sp

        if self.one:
            return B, sp.zeros(*B.shape)
        gam = ((B.T * B).inv() * B.T * Bf).applyfunc(sp.cancel)
        plant = (B * gam).applyfunc(sp.cancel)
        return plant, (plant - Bf).applyfunc(sp.cancel)

    def rest(self, B: Any, Bf: Any, N: Any) -> Any:
        import sympy as sp

        return N if self.one else (Bf.pinv() * B).applyfunc(sp.cancel) * N


def _linear_loop(st: "Structure", alg: Any, A: Any, B: Any, C: Any, Bf: Any, Ef: Any) -> tuple[Any, ...]:
    """The closed loop ż = A z − B_z F(C_z z) + s·D F̂(G z), F̂ⱼ(0) = clip(Hⱼ z) of the
    :attr:`Structure.multi_contact` structures (S1 [3.3], S2 [3.10]–[3.12], S3 [4.7]–[4.11],
    S5 [6.10]–[6.13], each with p contacts, SPEC §2, §3), in the matrix algebra ``alg``
    (:class:`_SymbolicAlgebra` for :meth:`Structure.symbolic`, :class:`_NumericAlgebra` for
    :meth:`Structure.numeric_loop`): one construction, evaluated either way.

    Plant ẋ = A x − B_f F(E_f x) + B u, y = C x. The observer of S3/S5 carries the compensation
    through the friction columns, so the observer error keeps the form [6.13] whatever the
    actuator can reach: x̂' = A x̂ + B u − s·B_f F̂(ŵ) + L(y − C x̂), u = N x̂ + s·Γ F̂(ŵ), with the
    allocation Γ = B⁺B_f (:func:`allocation`). Then z = [x, x̂] has the compensation columns
    dⱼ = [BΓⱼ; BΓⱼ − B_f,ⱼ] (for p = 1, B_f = B: d = [B; 0]); ŵ = E_f x̂ (S3) or
    E_f x̂ + k(y − C x̂) (S5), and hⱼ = [0, (B_f⁺ B N)ⱼ] (:func:`rest_gain`).

    Returns ``(A_z, B_z, C_z, D, G, H)``, the last three None without compensation."""
    n, m, p = A.shape[0], C.shape[0], Bf.shape[1]
    if not st.full_observer:  # output feedback u = Ky y
        Ky = alg.gain("Ky", (1, m))
        return A + B @ Ky @ C, Bf, Ef, None, None, None
    N = alg.gain("N", (1, n))
    Lk = alg.gain(st.observer_gain, (n, m))
    Acl = alg.block([[A, B @ N], [Lk @ C, A + B @ N - Lk @ C]])
    Bz = alg.block([[Bf], [alg.zeros(n, p)]])
    Cz = alg.block([[Ef, alg.zeros(p, n)]])
    if not st.compensated:
        return Acl, Bz, Cz, None, None, None
    plant_cols, observer_cols = alg.compensation(B, Bf)
    D = alg.block([[plant_cols], [observer_cols]])
    if st.compensation == "estimated":  # F̂ at the estimated velocity Ef x̂
        return Acl, Bz, Cz, D, alg.block([[alg.zeros(p, n), Ef]]), alg.zeros(p, 2 * n)
    k = alg.gain("k", (p, m))  # the SPR structure: F̂ at Ef x̂ + k(y − C x̂)
    return (Acl, Bz, Cz, D, alg.block([[k @ C, Ef - k @ C]]),
            alg.block([[alg.zeros(p, n), alg.rest(B, Bf, N)]]))


def _no_p_contact_form(st: "Structure") -> ScenarioError:
    multi = ", ".join(s.id for s in STRUCTURES.values() if s.multi_contact)
    return ScenarioError(f"structure: {st.id} has no p-contact form (choose from {multi})")


def _numeric_loop(st: "Structure", A: np.ndarray, B: np.ndarray, C: np.ndarray, Bf: np.ndarray,
                  Ef: np.ndarray, gains: Mapping[str, Any]) -> LoopMatrices:
    """:meth:`Structure.numeric_loop`: :func:`_linear_loop` evaluated in NumPy."""
    A = np.asarray(A, float)
    B = np.asarray(B, float).reshape(A.shape[0], -1)
    C = np.atleast_2d(np.asarray(C, float))
    Bf = np.asarray(Bf, float).reshape(A.shape[0], -1)
    Ef = np.atleast_2d(np.asarray(Ef, float))
    if not st.multi_contact:
        raise _no_p_contact_form(st)
    return LoopMatrices(*_linear_loop(st, _NumericAlgebra(st, gains), A, B, C, Bf, Ef))


def _symbolic_loop(st: "Structure", A: Any, B: Any, C: Any, E: Any, Bf: Any, Ef: Any) -> SymbolicParts:
    """:meth:`Structure.symbolic`: :func:`_linear_loop` in sympy (absent parts as zeros), or the
    1-contact builder of S4/S6."""
    import sympy as sp

    if not st.multi_contact:
        if not _one_contact(B, E, Bf, Ef):
            raise _no_p_contact_form(st)
        return st.symbolic_fn(A, B, C, E)
    alg = _SymbolicAlgebra(one=Bf is None)
    Bf, Ef = (B, E) if Bf is None else (Bf, Ef)
    Acl, Bz, Cz, D, G, H = _linear_loop(st, alg, A, B, C, Bf, Ef)
    nz, p = Acl.shape[0], Bf.shape[1]
    if D is None:
        D, G, H = sp.zeros(nz, p), sp.zeros(p, nz), sp.zeros(p, nz)
    return SymbolicParts(Acl, Bz, Cz, D, G, H, alg.gains, False)


def _controller_pd_output(A, B, C, E, G, Bf=None):
    m = C.shape[0]
    q = np.atleast_2d(E).shape[0]
    Ky = np.asarray(G["Ky"], dtype=float).reshape(-1)
    return _empty_controller(m) | dict(Ny=Ky, s=0.0, gy=np.zeros((q, m)), hy=np.zeros((q, m)),
                                       gw=np.zeros((q, 0)), hw=np.zeros((q, 0))), None


def _controller_observer(A, B, C, E, G, *, gain: str, comp: str, Bf=None):
    """Observer structures S2, S3, S5 for p ≥ 1 contacts (E: p×n): ξ = x̂, the observer
    [3.10], [4.8], [6.10] with the compensation rows w = E x̂ (S3) or E x̂ + k(y − C x̂) (S5)."""
    n, m = A.shape[0], C.shape[0]
    E = np.atleast_2d(E)
    p = E.shape[0]
    N = np.asarray(G["N"], dtype=float).reshape(-1)
    Lk = np.asarray(G[gain], dtype=float).reshape(n, m)
    s = float(G["scale"]) if comp != "none" else 0.0
    if comp == "spr":
        k = np.asarray(G["k"], dtype=float).reshape(p, m)
        gw, gy, hw = E - k @ C, k.copy(), rest_gain(B, Bf, N)
    elif comp == "estimated":
        gw, gy, hw = E.copy(), np.zeros((p, m)), np.zeros((p, n))
    else:
        gw, gy, hw = np.zeros((p, n)), np.zeros((p, m)), np.zeros((p, n))
    return dict(Fo=A - Lk @ C, Gu=B.reshape(-1).copy(), Gy=Lk, Nxi=N, Ny=np.zeros(m), s=s, gw=gw,
                gy=gy, hw=hw, hy=np.zeros((p, m)), Dxi=np.eye(n), Dy=np.zeros((n, m))), None


def _controller_reduced_order(A, B, C, E, G):
    J = 1.0 / B.reshape(-1)[1]
    n1, n2, Lr, Fvo = (float(G[k]) for k in ("n1", "n2", "L", "Fv_obs"))
    a = -(Fvo / J + Lr)
    return dict(Fo=np.array([[a]]), Gu=np.array([1.0 / J]), Gy=np.array([[a * Lr]]),
                Nxi=np.array([-n2]), Ny=np.array([-n1 - n2 * Lr]), s=float(G["r"]),
                gw=np.array([1.0]), gy=np.array([Lr]), hw=np.zeros(1), hy=np.zeros(1),
                Dxi=np.eye(1), Dy=np.array([[Lr]])), None


def _controller_pd_state(A, B, C, E, G):
    Kp, Kd, alpha = float(G["Kp"]), float(G["Kd"]), float(G["alpha"])
    if not np.allclose(E, C @ A):
        raise ScenarioError("structure: S6 needs the contact velocity to be the derivative of "
                            "the measured position (E = C A)")
    m2 = C.shape[0] + 1
    parts = dict(Fo=np.zeros((0, 0)), Gu=np.zeros(0), Gy=np.zeros((0, m2)), Nxi=np.zeros(0),
                 Ny=np.array([-Kp, -Kd]), s=alpha, gw=np.zeros(0), gy=np.array([0.0, 1.0]),
                 hw=np.zeros(0), hy=np.array([-Kp, 0.0]), Dxi=np.zeros((0, 0)), Dy=np.zeros((0, m2)))
    return parts, ("measured velocity", E)  # an extra measured channel: the velocity E x = C A x


# ------------------------------------------------------------------------------- the type
_ASPECTS: dict[tuple[str, str], Any] = {}


@dataclass(frozen=True)
class Structure:
    """One closed-loop structure (SPEC §3). Instances live in :data:`STRUCTURES`.

    Parameters
    ----------
    id : str
        ``"S1"`` … (the scenario files' ``structure`` value).
    title : str
        One line with the thesis section.
    gains : Mapping[str, str]
        Gain key → shape code (:data:`GAIN_SHAPES`), in the order scenario files list them.
    scale : str or None
        The gain that holds the compensation scale s (None: no compensation).
    observer : "n", 1 or 0
        Length of the observer initial state x̂0 (full order, reduced order, none).
    default_gains, default_design : Mapping
        Scenario defaults (e.g. ``scale = "comp_scale"`` with ``comp_scale = 1``).
    observer_gain : str or None
        Name of the full-order observer gain (``"K"`` or ``"L"``).
    compensation : str
        ``"none"``, ``"estimated"`` (F̂ at E x̂), ``"spr"`` (F̂ at E x̂ + k(y − C x̂)),
        ``"reduced"`` (reduced-order observer) or ``"merged"`` (F̂ at the true velocity).
    one_dof : bool
        Needs a 1-DOF plant x = [position, velocity], C = [1, 0], E = [0, 1].
    designable : bool
        ``workbench synthesize`` designs its gains (the SPR structure).
    multi_contact : bool
        The closed loop is also assembled for p friction contacts (:meth:`symbolic`,
        :meth:`numeric_loop`, ``verify.simulation.assemble.multi_closed_loop``).
    symbolic_fn : callable or None
        The symbolic 1-contact loop ``(A, B, C, E) -> SymbolicParts`` of a structure without a
        p-contact form (S4, S6); None for the :attr:`multi_contact` structures, whose loop is the
        one p-contact construction.
    """

    id: str
    title: str
    gains: Mapping[str, str]
    scale: str | None
    observer: Any
    symbolic_fn: Callable[..., SymbolicParts] | None = field(repr=False, compare=False)
    controller_fn: Callable[..., Any] = field(repr=False, compare=False)
    default_gains: Mapping[str, str] = field(default_factory=dict)
    default_design: Mapping[str, float] = field(default_factory=dict)
    observer_gain: str | None = None
    compensation: str = "none"
    one_dof: bool = False
    designable: bool = False
    multi_contact: bool = False

    def __post_init__(self) -> None:
        for name in ("gains", "default_gains", "default_design"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))

    # ---------------------------------------------------------------- derived facts
    @property
    def compensated(self) -> bool:
        """True when the structure feeds a compensation s·F̂ back (it has a scale gain)."""
        return self.scale is not None

    @property
    def merged(self) -> bool:
        """True when F̂ is evaluated at the true contact velocity (one merged law F − sF̂)."""
        return self.compensation == "merged"

    @property
    def full_observer(self) -> bool:
        """True for a full-order observer: z = (x, x̂), 2n states."""
        return self.observer == "n"

    @property
    def reduced_order(self) -> bool:
        """True for the reduced-order (one-state) velocity observer."""
        return self.observer == 1

    def observer_size(self, n: int) -> int:
        """Length of x̂ for a plant with n states."""
        return {"n": n, 1: 1, 0: 0}[self.observer]

    def gain_shape(self, key: str, n: int, m: int, p: int = 1) -> tuple[int, int]:
        """Shape of gain ``key`` for a plant with n states, m outputs and p contacts."""
        return GAIN_SHAPES[self.gains[key]](n, m, p)

    def state_names(self, plant_states: tuple[str, ...] | list[str]) -> tuple[str, ...]:
        """Names of the closed-loop state z given the plant's state names."""
        x = list(plant_states)
        if self.full_observer:
            return tuple(x + [f"est. {s}" for s in x])
        if self.reduced_order:
            return tuple(x + ["est. rate [rad/s]"])
        return tuple(x)

    # ---------------------------------------------------------------- closed loop, controller
    def symbolic(self, A: Any, B: Any, C: Any, E: Any, Bf: Any = None, Ef: Any = None) -> SymbolicParts:
        """The symbolic closed loop for the plant ẋ = A x − B_f F(E_f x) + B u, y = C x (sympy
        matrices; ``Bf`` n×p and ``Ef`` p×n, default the 1-contact port B_f = B, E_f = E)
        [SPEC §2, §3].

        One construction for every p (S1 [3.3], S2 [3.10]–[3.12], S3 [4.7]–[4.11], S5
        [6.10]–[6.13]): the p = 1 case, with ``Bf``, ``Ef`` absent or equal to ``B``, ``E``, is
        the 1-contact form; :meth:`numeric_loop` is the same construction evaluated in NumPy.
        S4 and S6 have one contact only (a ``ScenarioError`` for p > 1).

        Examples
        --------
        >>> import sympy as sp
        >>> A, B = sp.Matrix([[0, 1], [0, -1]]), sp.Matrix([0, 1])
        >>> Bf, Ef = sp.Matrix([[0, 0], [1, 1]]), sp.Matrix([[0, 1], [0, 1]])
        >>> parts = get_structure("S3").symbolic(A, B, sp.Matrix([[1, 0]]), Ef[0, :], Bf, Ef)
        >>> parts.b.shape, parts.g.shape, parts.d[:, 1].T
        ((4, 2), (2, 4), Matrix([[0, 1, 0, 0]]))
        """
        return _symbolic_loop(self, A, B, C, E, Bf, Ef)

    def numeric_loop(self, A: Any, B: Any, C: Any, Bf: Any, Ef: Any,
                     gains: Mapping[str, Any]) -> LoopMatrices:
        """The linear part (A, B, C, D, G, H) of the closed loop of p ≥ 1 friction contacts for
        the numeric plant ẋ = A x − B_f F(E_f x) + B u, y = C x (``Bf`` n×p, ``Ef`` p×n) and
        numeric ``gains`` (S1 ``Ky``; S2 ``N``, ``K``; S3 ``N``, ``L``; S5 ``N``, ``L``, ``k``
        (p×m)): the :attr:`multi_contact` structures (SPEC §2, §3).

        It is :meth:`symbolic`'s construction evaluated in NumPy (one builder,
        ``_linear_loop``; the allocation Γ = B⁺B_f by least squares, :func:`allocation`).

        Examples
        --------
        >>> import numpy as np
        >>> A, B, C = np.array([[0.0, 1.0], [0.0, -1.0]]), np.array([[0.0], [1.0]]), np.array([[1.0, 0.0]])
        >>> M = get_structure("S1").numeric_loop(A, B, C, B, np.array([[0.0, 1.0]]), {"Ky": [[-2.0]]})
        >>> M.A.tolist(), M.B.shape, M.D is None
        ([[0.0, 1.0], [-2.0, -1.0]], (2, 1), True)
        """
        return _numeric_loop(self, A, B, C, Bf, Ef, gains)

    def controller(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, E: np.ndarray,
                   gains: Mapping[str, Any], Bf: np.ndarray | None = None,
                   ) -> tuple[ControllerParts, tuple[str, np.ndarray] | None]:
        """The controller in the generic sampled-data form (``verify.sampled.ControllerForm``
        fields), and an extra measured channel ``(name, row)`` if the structure needs one.

        For p contacts (:attr:`multi_contact` structures) ``E`` is the p×n matrix of contact
        velocities and ``Bf`` the n×p friction columns; the compensation rows (``gw``, ``gy``,
        ``hw``, ``hy``) then have p rows."""
        extra = {} if Bf is None else {"Bf": np.asarray(Bf, float)}
        return self.controller_fn(np.asarray(A, float), np.asarray(B, float), np.asarray(C, float),
                                  np.asarray(E, float), gains, **extra)

    # ---------------------------------------------------------------- aspects from above
    def aspect(self, name: str, default: Any = None) -> Any:
        """What a layer above models registered for this structure under ``name``
        (e.g. ``"equilibria"``: its closed-form equilibrium set), or ``default``."""
        return _ASPECTS.get((self.id, name), default)


def register_aspect(structure: str | Structure, name: str, value: Any) -> Any:
    """Attach ``value`` to a structure under ``name`` (called by ``verify``, the pipeline, ...).

    Returns ``value``, so it can decorate a function::

        @functools.partial(register_aspect, S3, "equilibria")
        def full_order_observer_set(...): ...
    """
    sid = structure.id if isinstance(structure, Structure) else get_structure(structure).id
    _ASPECTS[(sid, name)] = value
    return value


_COMP = {"scale": "comp_scale"}
S1 = Structure("S1", "PD output feedback, no compensation (§3.2)", {"Ky": "row_m"}, None, 0,
               None, _controller_pd_output, multi_contact=True)
S2 = Structure("S2", "observer-based output feedback, no compensation (§3.3)",
               {"N": "row_n", "K": "mat_nm"}, None, "n", None,
               functools.partial(_controller_observer, gain="K", comp="none"),
               observer_gain="K", multi_contact=True)
S3 = Structure("S3", "full-order observer + compensation at the estimated velocity (§4.2.2)",
               {"N": "row_n", "L": "mat_nm", "scale": "scalar"}, "scale", "n",
               None,
               functools.partial(_controller_observer, gain="L", comp="estimated"),
               default_gains=_COMP, default_design={"comp_scale": 1.0}, observer_gain="L",
               compensation="estimated", multi_contact=True)
S4 = Structure("S4", "reduced-order velocity observer + scaled compensation (§5.3)",
               {"n1": "scalar", "n2": "scalar", "L": "scalar", "r": "scalar", "Fv_obs": "scalar"},
               "r", 1, _symbolic_reduced_order, _controller_reduced_order,
               default_gains={"r": "r"}, compensation="reduced", one_dof=True)
S5 = Structure("S5", "the SPR design structure (§6.3)",
               {"N": "row_n", "L": "mat_nm", "k": "mat_pm", "scale": "scalar"}, "scale", "n",
               None,
               functools.partial(_controller_observer, gain="L", comp="spr"),
               default_gains=_COMP, default_design={"comp_scale": 1.0}, observer_gain="L",
               compensation="spr", designable=True, multi_contact=True)
S6 = Structure("S6", "state-feedback PD + scaled compensation (§7.2)",
               {"Kp": "scalar", "Kd": "scalar", "alpha": "scalar"}, "alpha", 0,
               _symbolic_pd_state, _controller_pd_state, default_gains={"alpha": "alpha"},
               compensation="merged", one_dof=True)

#: Structure id → :class:`Structure`, in thesis order (read-only).
STRUCTURES: Mapping[str, Structure] = MappingProxyType({s.id: s for s in (S1, S2, S3, S4, S5, S6)})


def get_structure(structure: str | Structure) -> Structure:
    """The :class:`Structure` for an id (or the structure itself).

    Raises
    ------
    ScenarioError
        For an unknown id (the message names it and lists the known ones).
    """
    if isinstance(structure, Structure):
        return structure
    try:
        return STRUCTURES[structure]
    except (KeyError, TypeError):
        raise ScenarioError(f"structure: unknown structure {structure!r} "
                            f"(choose from {', '.join(STRUCTURES)})") from None

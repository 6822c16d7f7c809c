"""Frictional plants ``ẋ = A x − B F(E x) + B u``, ``y = C x`` [6.9] (SPEC §2).

A :class:`FrictionalPlant` keeps ``A, B, C, E`` as immutable sympy matrices of named
parameters (so closed loops and SPR conditions can be derived symbolically) together with the
parameter values, their units, and a :class:`FrictionSpec` that builds the friction law from the
same parameters (so a sweep over ``Fs`` or ``vs`` changes the law as well as the matrices).
:meth:`FrictionalPlant.numeric` gives the NumPy form used by synthesis and verification.

The optional p-contact form ``ẋ = A x − B_f F(E_f x) + B u`` (SPEC §2, beyond the thesis) is
given by ``Bf`` (n×p), ``Ef`` (p×n) and one friction spec per contact.
"""
from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
import sympy as sp

from workbench.errors import PlantError
from workbench.models import friction as fr

__all__ = ["FrictionSpec", "FrictionalPlant", "NumericPlant", "PlantError", "friction_spec"]


def _frozen(mapping: Mapping[str, Any] | None) -> Mapping[str, Any]:
    return MappingProxyType(dict(mapping or {}))


@dataclass(frozen=True)
class FrictionSpec:
    """How to build a friction law from plant parameters.

    Parameters
    ----------
    kind
        A law kind accepted by :func:`workbench.models.friction.law_from_spec`
        (``"viscous"``, ``"coulomb"``, ``"coulomb-static"``, ``"stribeck-exp"``,
        ``"stribeck-rational"``, ``"stribeck-sqrt"``) or ``"asymmetric"``.
    fields
        Law field → parameter name (str) or number. Unused for ``"asymmetric"``.
    positive, negative
        Branch specs for ``kind="asymmetric"`` (v > 0 and v < 0) [5.2], [6.28]–[6.30].
    """

    kind: str
    fields: Mapping[str, str | float] = field(default_factory=dict)
    positive: "FrictionSpec | None" = None
    negative: "FrictionSpec | None" = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "fields", _frozen(self.fields))
        if self.kind == "asymmetric" and (self.positive is None or self.negative is None):
            raise PlantError("friction: an asymmetric law needs both 'positive' and 'negative' branches")

    def build(self, params: Mapping[str, float]) -> Any:
        """Return the friction law with parameter names replaced by ``params`` values."""
        if self.kind == "asymmetric":
            assert self.positive is not None and self.negative is not None
            return fr.Asymmetric(self.positive.build(params), self.negative.build(params))
        values: dict[str, float] = {}
        for name, ref in self.fields.items():
            if isinstance(ref, str):
                if ref not in params:
                    raise PlantError(f"friction.{name}: unknown parameter {ref!r}")
                values[name] = float(params[ref])
            else:
                values[name] = float(ref)
        return fr.law_from_spec(self.kind, **values)

    def parameter_names(self) -> set[str]:
        """Names of plant parameters this spec reads."""
        if self.kind == "asymmetric":
            assert self.positive is not None and self.negative is not None
            return self.positive.parameter_names() | self.negative.parameter_names()
        return {v for v in self.fields.values() if isinstance(v, str)}


@dataclass(frozen=True)
class NumericPlant:
    """NumPy form of a :class:`FrictionalPlant` at given parameter values.

    Attributes
    ----------
    A : (n, n) ndarray
    B : (n, 1) ndarray
        Input and friction port.
    C : (m, n) ndarray
        Measured outputs.
    E : (1, n) ndarray
        Velocity at the frictional contact.
    friction
        The friction law (``F`` of [6.9]); for p contacts the first one.
    params : mapping
        Parameter values used.
    Bf, Ef, frictions
        p-contact form (``Bf`` n×p, ``Ef`` p×n, one law per contact); for one contact
        ``Bf = B``, ``Ef = E``.
    """

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    friction: Any
    params: Mapping[str, float]
    Bf: np.ndarray
    Ef: np.ndarray
    frictions: tuple[Any, ...]
    state_names: tuple[str, ...]
    output_names: tuple[str, ...]

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def contacts(self) -> int:
        """Number of frictional contacts p."""
        return self.Bf.shape[1]

    def is_controllable(self) -> bool:
        """(A, B) controllable (rank test on the scaled controllability matrix)."""
        return _rank_full(_ctrb(self.A, self.B))

    def is_observable(self) -> bool:
        """(C, A) observable (rank test on the scaled observability matrix)."""
        return _rank_full(_ctrb(self.A.T, self.C.T))

    def to_statespace(self) -> Any:
        """The linear part of [6.9] as a ``control.StateSpace``.

        ``ẋ = A x + B w``, ``y = C x`` with the one input ``w = u − F(E x)``, the net force (or
        torque) at the port where control and friction act; states and outputs carry the
        plant's names. :meth:`FrictionalPlant.from_statespace` takes it back (with ``E`` and
        the friction law). p-contact plants are refused (their friction has its own port).

        Returns
        -------
        control.StateSpace
            Continuous-time, ``D = 0``.
        """
        import control  # python-control loads scipy.signal: only when asked

        if self.contacts > 1:
            raise PlantError(f"{self.name}: to_statespace needs one frictional contact, the plant has {self.contacts}")
        m = self.C.shape[0]
        return control.ss(self.A, self.B, self.C, np.zeros((m, 1)), inputs=["w"],
                          states=_unique_labels(self.state_names, "x"), outputs=_unique_labels(self.output_names, "y"),
                          name=self.name.replace(".", "_"))  # python-control refuses '.' in names


def _unique_labels(names: tuple[str, ...], prefix: str) -> list[str]:
    """Signal names for python-control (which requires them distinct)."""
    names = tuple(str(x).replace(".", "_") for x in names)  # '.' is not allowed by python-control
    return list(names) if len(set(names)) == len(names) else [f"{prefix}{i + 1}" for i in range(len(names))]


def _default_labels(labels: list[str], prefix: str) -> bool:
    """python-control's generated names ``x[0]``, ``x[1]`` ... (no information to keep)."""
    return all(lab == f"{prefix}[{i}]" for i, lab in enumerate(labels))


def _numeric_matrix(value: Any, field_: str) -> sp.ImmutableMatrix:
    """A finite real matrix as sympy numbers (integers stay integers, other entries Floats)."""
    try:
        a = np.atleast_2d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise PlantError(f"{field_}: expected a real matrix, got {type(value).__name__}") from None
    if a.ndim != 2:
        raise PlantError(f"{field_}: expected a 2-D matrix, got {a.ndim}-D")
    if not np.all(np.isfinite(a)):
        raise PlantError(f"{field_}: non-finite entries")
    return sp.ImmutableMatrix(a.shape[0], a.shape[1],
                              [sp.Integer(int(x)) if float(x).is_integer() and abs(x) < 2**53 else sp.Float(float(x))
                               for x in a.ravel()])


def friction_spec(friction: Any, field_: str = "friction") -> FrictionSpec:
    """A :class:`FrictionSpec` from a spec, a law object or a scenario-style table.

    Parameters
    ----------
    friction
        A :class:`FrictionSpec`; a static law of :mod:`workbench.models.friction` (its fields
        become numbers); or a mapping as in a scenario file (``{"law": "stribeck-exp",
        "Fc": 0.39, ...}``, asymmetric laws with ``positive`` / ``negative`` tables).
    field_
        Name used in error messages.
    """
    import dataclasses

    if isinstance(friction, FrictionSpec):
        return friction
    if isinstance(friction, Mapping):
        data = dict(friction)
        kind = data.pop("law", data.pop("kind", None))
        if not isinstance(kind, str):
            raise PlantError(f"{field_}.law: expected a law name, got {type(kind).__name__}")
        if kind == "asymmetric":
            if set(data) != {"positive", "negative"}:
                raise PlantError(f"{field_}: an asymmetric law needs exactly 'positive' and 'negative' branches")
            return FrictionSpec("asymmetric", positive=friction_spec(data["positive"], f"{field_}.positive"),
                                negative=friction_spec(data["negative"], f"{field_}.negative"))
        return FrictionSpec(kind, data)
    if isinstance(friction, fr.Asymmetric):
        return FrictionSpec("asymmetric", positive=friction_spec(friction.positive, f"{field_}.positive"),
                            negative=friction_spec(friction.negative, f"{field_}.negative"))
    kinds = {cls: kind for kind, cls in fr.LAW_KINDS.items()}
    kind = kinds.get(type(friction))
    if kind is None or not dataclasses.is_dataclass(friction):
        raise PlantError(f"{field_}: expected a FrictionSpec, a static friction law ({', '.join(fr.LAW_KINDS)}, "
                         f"asymmetric) or a table with 'law', got {type(friction).__name__}")
    return FrictionSpec(kind, {f.name: float(getattr(friction, f.name)) for f in dataclasses.fields(friction)})


def _ctrb(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    blocks = [B]
    for _ in range(A.shape[0] - 1):
        blocks.append(A @ blocks[-1])
    return np.hstack(blocks)


def _rank_full(M: np.ndarray) -> bool:
    n = M.shape[0]
    # Scale columns so that badly scaled plants (J = 1e-6 ... 1e3) are judged fairly.
    norms = np.linalg.norm(M, axis=0)
    norms[norms == 0] = 1.0
    s = np.linalg.svd(M / norms, compute_uv=False)
    return bool(s.size >= n and s[n - 1] > 1e-10 * max(s[0], 1e-300))


@dataclass(frozen=True)
class FrictionalPlant:
    """A plant of the class [6.9] with symbolic matrices of named parameters.

    Parameters
    ----------
    name
        Library name, e.g. ``"rotating-arm-6.1"``.
    A, B, C, E
        sympy matrices (n×n, n×1, m×n, 1×n) in the parameter symbols.
    params
        Parameter name → value (SI units, see ``units``).
    friction
        The friction law at the contact, as a :class:`FrictionSpec`.
    units
        Parameter name → unit string.
    state_names, output_names
        Names with units, e.g. ``"angle [rad]"``.
    description
        One line, with the thesis reference.
    Bf, Ef, frictions
        Optional p-contact form (SPEC §2).
    positive
        Parameters that must be strictly positive (inertias, masses, stiffnesses).
    """

    name: str
    A: sp.ImmutableMatrix
    B: sp.ImmutableMatrix
    C: sp.ImmutableMatrix
    E: sp.ImmutableMatrix
    params: Mapping[str, float]
    friction: FrictionSpec
    units: Mapping[str, str] = field(default_factory=dict)
    state_names: tuple[str, ...] = ()
    output_names: tuple[str, ...] = ()
    description: str = ""
    Bf: sp.ImmutableMatrix | None = None
    Ef: sp.ImmutableMatrix | None = None
    frictions: tuple[FrictionSpec, ...] = ()
    positive: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for key in ("A", "B", "C", "E", "Bf", "Ef"):
            value = getattr(self, key)
            if value is not None:
                object.__setattr__(self, key, sp.ImmutableMatrix(value))
        object.__setattr__(self, "params", _frozen({k: float(v) for k, v in self.params.items()}))
        object.__setattr__(self, "units", _frozen(self.units))
        n = self.A.shape[0]
        shapes = {"A": (n, n), "B": (n, 1), "E": (1, n)}
        for key, shape in shapes.items():
            if getattr(self, key).shape != shape:
                raise PlantError(f"{self.name}.{key}: shape {getattr(self, key).shape}, expected {shape}")
        if self.C.shape[1] != n:
            raise PlantError(f"{self.name}.C: shape {self.C.shape}, expected (m, {n})")
        for i in range(self.C.shape[0]):
            if all(e.is_zero is True for e in self.C.row(i)):
                which = f"output {i + 1} ({self.output_names[i]!r})" if i < len(self.output_names) else f"output {i + 1}"
                raise PlantError(f"{self.name}.C: {self.C.tolist()} has the zero row {i + 1}: {which} measures "
                                 f"nothing (the observer reads y = C x); give its measured states")
        if (self.Bf is None) != (self.Ef is None):
            raise PlantError(f"{self.name}: Bf and Ef must be given together")
        if self.Bf is not None:
            p = self.Bf.shape[1]
            if self.Bf.shape[0] != n or self.Ef.shape != (p, n) or len(self.frictions) != p:
                raise PlantError(f"{self.name}: p-contact form needs Bf (n×p), Ef (p×n) and p friction laws")
        if not self.state_names:
            object.__setattr__(self, "state_names", tuple(f"x{i + 1}" for i in range(n)))
        if not self.output_names:
            object.__setattr__(self, "output_names", tuple(f"y{i + 1}" for i in range(self.C.shape[0])))
        for name, value in self.params.items():
            if not math.isfinite(value):
                raise PlantError(f"{self.name}.params.{name}: non-finite value {value!r}")
        free = set().union(*(m.free_symbols for m in self.matrices()))
        unknown = sorted(s.name for s in free if s.name not in self.params)
        if unknown:
            raise PlantError(f"{self.name}: matrices use undeclared parameters {', '.join(unknown)}")

    @classmethod
    def from_statespace(cls, sys: Any, E: Any, friction: Any, *, name: str = "statespace",
                        params: Mapping[str, float] | None = None, description: str = "",
                        positive: tuple[str, ...] = ()) -> "FrictionalPlant":
        """A plant [6.9] from a python-control model of its linear part.

        The model is ``ẋ = A x + B w``, ``y = C x`` with one input, the net force
        ``w = u − F(E x)`` at the port where control and friction act (SPEC §2); this is what
        :meth:`NumericPlant.to_statespace` returns. The matrices become numeric sympy matrices
        (no parameters), so everything downstream (synthesis, verification, scenarios) works
        as for a library plant.

        Parameters
        ----------
        sys : control.StateSpace
            Continuous-time, one input, ``D = 0``; ``A`` (n×n) [1/s], ``B`` (n×1), ``C`` (m×n).
            Non-default state and output names are kept.
        E : array_like
            Contact velocity row (1×n, or a flat vector of n numbers) [6.9].
        friction
            The friction law at the contact: a :class:`FrictionSpec`, a static law of
            :mod:`workbench.models.friction` (e.g. ``law_from_spec("stribeck-exp", Fc=0.39,
            Fs=0.57, vs=0.07, delta=1.0)``) or a scenario-style table (``{"law": ..., ...}``).
        name, description
            Identification of the plant.
        params
            Named parameters the friction spec may refer to (by name), with their values.
        positive
            Names in ``params`` that must stay strictly positive.

        Returns
        -------
        FrictionalPlant

        Raises
        ------
        PlantError
            One line naming the field (``sys``, ``sys.B``, ``sys.D``, ``E``, ``friction`` ...).
        """
        try:
            import control
        except ImportError:  # pragma: no cover - python-control is a dependency
            raise PlantError("sys: python-control is not installed") from None
        if not isinstance(sys, control.StateSpace):
            raise PlantError(f"sys: expected a control.StateSpace, got {type(sys).__name__}")
        if sys.isdtime(strict=True):
            raise PlantError(f"sys.dt: expected a continuous-time model, got dt = {sys.dt!r}")
        A = _numeric_matrix(sys.A, "sys.A")
        n = A.shape[0]
        if n == 0 or A.shape != (n, n):
            raise PlantError(f"sys.A: shape {A.shape}, expected a square matrix with at least one state")
        B = _numeric_matrix(sys.B, "sys.B")
        if B.shape != (n, 1):
            raise PlantError(f"sys.B: shape {B.shape}, expected ({n}, 1): one input, the force port of u and friction")
        C = _numeric_matrix(sys.C, "sys.C")
        D = np.asarray(sys.D, dtype=float)
        if D.size and np.max(np.abs(D)) != 0.0:
            raise PlantError(f"sys.D: expected zero (y = C x [6.9]), got max |D| = {np.max(np.abs(D)):.4g}")
        Erow = np.asarray(E, dtype=float) if not isinstance(E, sp.MatrixBase) else np.array(E, dtype=float)
        if Erow.ndim == 1:
            Erow = Erow.reshape(1, -1)
        if Erow.shape != (1, n):
            raise PlantError(f"E: shape {Erow.shape}, expected (1, {n})")
        E_ = _numeric_matrix(Erow, "E")
        states = [] if _default_labels(list(sys.state_labels), "x") else list(sys.state_labels)
        outputs = [] if _default_labels(list(sys.output_labels), "y") else list(sys.output_labels)
        spec = friction_spec(friction)
        plant = cls(name=name, A=A, B=B, C=C, E=E_, params=dict(params or {}), friction=spec,
                    state_names=tuple(states), output_names=tuple(outputs), description=description,
                    positive=tuple(positive))
        unknown = sorted(plant.friction_parameters() - set(plant.params))
        if unknown:
            raise PlantError(f"friction: unknown parameter {unknown[0]!r} (pass it in params)")
        try:
            plant.numeric()  # builds the law: invalid fields or values surface here
        except PlantError:
            raise
        except ValueError as exc:
            raise PlantError(f"friction: {exc}") from None
        return plant

    # ------------------------------------------------------------------ queries
    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Number of measured outputs."""
        return self.C.shape[0]

    def friction_parameters(self) -> set[str]:
        """Names of the parameters the friction law(s) read."""
        specs = self.frictions or (self.friction,)
        return set().union(*(spec.parameter_names() for spec in specs))

    def matrices(self) -> list[sp.ImmutableMatrix]:
        """The symbolic matrices (A, B, C, E and, if present, Bf, Ef)."""
        mats = [self.A, self.B, self.C, self.E]
        if self.Bf is not None:
            mats += [self.Bf, self.Ef]
        return mats

    def symbols(self) -> dict[str, sp.Symbol]:
        """Parameter name → sympy symbol (real)."""
        return {name: sp.Symbol(name, real=True) for name in self.params}

    def values(self, **overrides: float) -> dict[str, float]:
        """Parameter values with ``overrides`` applied and physically validated."""
        unknown = sorted(set(overrides) - set(self.params))
        if unknown:
            raise PlantError(f"{self.name}: unknown parameter {unknown[0]!r}")
        values = dict(self.params)
        for k, v in overrides.items():
            try:
                v = float(v)
            except (TypeError, ValueError, OverflowError):
                raise PlantError(f"{self.name}.params.{k}: expected a finite number, got {type(v).__name__}") from None
            if not math.isfinite(v):
                raise PlantError(f"{self.name}.params.{k}: non-finite value {v!r}")
            values[k] = v
        for k in self.positive:
            if values[k] <= 0:
                raise PlantError(f"plant.params.{k}: must be > 0 (plant {self.name}), got {values[k]!r}")
        return values

    def numeric(self, **overrides: float) -> NumericPlant:
        """NumPy matrices and the friction law at the (overridden) parameter values."""
        return self._numeric_at(self.values(**overrides), None)

    def numeric_each(self, overrides: Iterable[Mapping[str, float]]) -> Iterator[NumericPlant]:
        """:meth:`numeric` at each of ``overrides`` in turn (e.g. the corners of a parameter box),
        with the same numbers to the bit and the same errors, at the same item: the matrices are
        evaluated (and checked) once per distinct value of the parameters they contain, and each
        friction law is built once per distinct value of its own parameters. A generator, so the
        caller may stop between two plants.

        Examples
        --------
        >>> from workbench.models.library import get_plant
        >>> arm = get_plant("rotating-arm-6.1")
        >>> a, b = arm.numeric_each([{"J": 0.02}, {"J": 0.02, "Fs_p": 0.6}])
        >>> bool((a.A == arm.numeric(J=0.02).A).all()) and a.A is not b.A
        True
        """
        memo: tuple[dict[bytes, Any], dict[tuple[int, bytes], Any]] = ({}, {})
        for o in overrides:
            yield self._numeric_at(self.values(**dict(o)), memo)

    def _numeric_at(self, values: Mapping[str, float],
                    memo: tuple[dict[bytes, Any], dict[tuple[int, bytes], Any]] | None) -> NumericPlant:
        """:meth:`numeric` at validated ``values``; ``memo``: the matrices and laws of earlier
        calls of one :meth:`numeric_each` (keyed by the bits of the parameters they read)."""
        if memo is None:
            mats = self._checked_matrices(values)
        else:
            key = np.array([values[k] for k in self._matrix_parameters()], dtype=float).tobytes()
            known = memo[0].get(key)
            if known is None:
                known = memo[0][key] = self._checked_matrices(values)
            mats = [M.copy() for M in known]
        A, B, C, E = mats[:4]
        specs = self.frictions if self.Bf is not None else (self.friction,)
        if memo is None:
            laws = tuple(spec.build(values) for spec in specs)
        else:
            built = []
            for i, spec in enumerate(specs):
                lkey = (i, np.array([values[k] for k in sorted(spec.parameter_names())], dtype=float).tobytes())
                law = memo[1].get(lkey)
                if law is None:
                    law = memo[1][lkey] = spec.build(values)
                built.append(law)
            laws = tuple(built)
        Bf, Ef = (mats[4], mats[5]) if self.Bf is not None else (B.copy(), E.copy())
        return NumericPlant(
            name=self.name, A=A, B=B, C=C, E=E, friction=laws[0], params=MappingProxyType(dict(values)),
            Bf=Bf, Ef=Ef, frictions=laws, state_names=self.state_names, output_names=self.output_names,
        )

    def _checked_matrices(self, values: Mapping[str, float]) -> list[np.ndarray]:
        """The matrices at ``values``, refused when an entry is not finite or a contact's friction
        does not oppose its velocity."""
        with np.errstate(all="ignore"):
            try:
                mats = [np.array(M, dtype=float) for M in self._matrix_function()(*[values[k] for k in self.params])]
            except ZeroDivisionError:
                raise PlantError(f"{self.name}: matrix has non-finite entries at these parameter values") from None
        for M in mats:
            if not np.all(np.isfinite(M)):
                raise PlantError(f"{self.name}: matrix has non-finite entries at these parameter values")
        if self.Bf is not None:
            self._check_friction_opposes(mats[4], mats[5], values)
        else:
            self._check_friction_opposes(mats[1], mats[3], values)
        return mats

    def _matrix_parameters(self) -> tuple[str, ...]:
        """The parameters the matrices contain (in the order of ``params``; built once)."""
        names = self.__dict__.get("_matrix_names")
        if names is None:
            free = {str(x) for M in self.matrices() for x in M.free_symbols}
            names = tuple(k for k in self.params if k in free)
            object.__setattr__(self, "_matrix_names", names)
        return names

    def _check_friction_opposes(self, Bf: np.ndarray, Ef: np.ndarray, values: Mapping[str, float]) -> None:
        """Each contact's friction force must oppose its velocity: e_i·b_i > 0 (SPEC §2; a
        negative mass or inertia flips the sign). Refused here, so ``describe`` refuses the same
        plant the closed loop would, with the parameters that enter e_i·b_i named."""
        for i in range(Bf.shape[1]):
            cb = float(Ef[i] @ Bf[:, i])
            if cb > 0.0:
                continue
            Bs, Es = (self.Bf, self.Ef) if self.Bf is not None else (self.B, self.E)
            syms = sorted(str(x) for x in (Es[i, :] * Bs[:, i])[0, 0].free_symbols)
            names = ", ".join(f"plant.params.{k} = {values[k]:g}" for k in syms if k in values)
            raise PlantError(f"{'plant.params.' + syms[0] if syms else 'plant'}: friction contact {i + 1} of "
                             f"{self.name} does not oppose its velocity (E·B = {cb:g}, must be > 0)"
                             + (f" at {names}" if names else "")
                             + "; a mass or inertia must be positive")

    def _matrix_function(self) -> Any:
        """The matrices as one lambdified NumPy function of the parameters (built once)."""
        fn = self.__dict__.get("_numeric_fn")
        if fn is None:
            syms = [sp.Symbol(k, real=True) for k in self.params]
            # lambdify prints a Float with its own precision (15 digits for a double): at 17 digits
            # the generated code reads back the same doubles (numbers from files, from_statespace).
            mats = [sp.Matrix(M).xreplace({f: sp.Float(f, 17) for f in M.atoms(sp.Float)}) for M in self.matrices()]
            from workbench.models.expressions import lambdify_numpy

            fn = lambdify_numpy(syms, mats)
            object.__setattr__(self, "_numeric_fn", fn)
        return fn

    def describe(self, **overrides: float) -> dict[str, Any]:
        """JSON-ready description: matrices, friction law, λ, controllability/observability."""
        num = self.numeric(**overrides)
        law = num.friction
        out: dict[str, Any] = {
            "name": self.name,
            "description": self.description,
            "states": list(self.state_names),
            "outputs": list(self.output_names),
            "params": dict(num.params),
            "units": dict(self.units),
            "A_symbolic": [[str(e) for e in row] for row in self.A.tolist()],
            "A": num.A.tolist(), "B": num.B.tolist(), "C": num.C.tolist(), "E": num.E.tolist(),
            "friction": law.describe(),
            "sector_bound": sector_bound_report(law),
            "controllable": num.is_controllable(),
            "observable": num.is_observable(),
            "contacts": num.contacts,
        }
        if num.contacts > 1:
            out["frictions"] = [l.describe() for l in num.frictions]
            out["sector_bounds"] = [sector_bound_report(l) for l in num.frictions]
        return out


def sector_bound_report(law: Any) -> dict[str, Any]:
    """λ of [6.5] per branch, of the Stribeck curve alone and with branch viscous terms.

    ``lambda_plus``/``lambda_minus`` are the branch values of the Stribeck curve g (the SPEC §1
    reference values, e.g. −2.572 and −1.625 for Table 6.1); ``lambda`` is the value synthesis
    uses: the worse branch including any viscous term kept inside the law.
    """
    try:
        report: dict[str, Any] = {"lambda": float(law.sector_bound(include_viscous=True)), "finite": True}
        if isinstance(law, fr.Asymmetric):
            report["lambda_plus"] = float(law.positive.sector_bound(include_viscous=False))
            report["lambda_minus"] = float(law.negative.sector_bound(include_viscous=False))
            report["lambda_plus_with_viscous"] = float(law.positive.sector_bound(include_viscous=True))
            report["lambda_minus_with_viscous"] = float(law.negative.sector_bound(include_viscous=True))
        else:
            lam = float(law.sector_bound(include_viscous=False))
            report["lambda_plus"] = report["lambda_minus"] = lam
        return report
    except fr.NoFiniteSectorBound as exc:
        return {"lambda": None, "finite": False, "reason": str(exc)}

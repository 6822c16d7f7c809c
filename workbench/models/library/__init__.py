"""Reference plants of SPEC §6, built symbolically.

| name | plant | source |
|---|---|---|
| ``rotating-arm-4.1`` | 1-DOF arm, symmetric exponential Stribeck δ = 2 | Table 4.1 |
| ``rotating-arm-5.1`` | 1-DOF arm, asymmetric Stribeck δ = 1, observer Fv = 0.0809 | Table 5.1 |
| ``rotating-arm-6.1`` | 1-DOF arm, asymmetric Stribeck δ = 1, A with Fv⁻ | Table 6.1 |
| ``flexible-servo`` | 4-state flexible servo, Coulomb friction on the motor | §3.2, [3.1], Table 3.1 |
| ``furuta-printed`` | Furuta pendulum, A as the thesis prints it | §3.3, [3.8], Table 3.2 |
| ``furuta`` | Furuta pendulum derived from its Lagrangian, linearised about upright | beyond the print |
| ``two-mass-drive`` | motor with Stribeck friction, compliant shaft, load; motor position measured | beyond the thesis |
| ``two-mass-drive-load`` | the same with only the load position measured (non-collocated) | SPEC §4 |
| ``two-contact-stage`` | two bodies with a friction contact each, coupled by a spring | SPEC §2 p contacts |
"""
from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import sympy as sp

from workbench.models.plant import FrictionalPlant, FrictionSpec
from workbench.errors import PlantError

__all__ = ["PLANTS", "get_plant", "plant_names", "rotating_arm", "flexible_servo", "furuta",
           "two_mass_drive", "two_contact_stage", "furuta_lagrangian"]

_ARM_UNITS = {"J": "kg·m²", "Fv": "N·m·s/rad", "Fc": "N·m", "Fs": "N·m", "vs": "rad/s", "delta": "1"}


def _sym(*names: str) -> tuple[sp.Symbol, ...]:
    return tuple(sp.Symbol(n, real=True) for n in names)


def _stribeck(prefix: str = "", kind: str = "stribeck-exp", Fv: str | float = 0.0) -> FrictionSpec:
    return FrictionSpec(kind, {"Fc": f"Fc{prefix}", "Fs": f"Fs{prefix}", "vs": f"vs{prefix}",
                               "delta": f"delta{prefix}", "Fv": Fv})


def rotating_arm(table: str = "6.1") -> FrictionalPlant:
    """The 1-DOF rotating arm of §4.2, §5.2, §6.5: x = [angle, rate], A = [[0,1],[0,−Fv/J]].

    Parameters
    ----------
    table
        ``"4.1"`` (symmetric, exponential Stribeck δ = 2), ``"5.1"`` or ``"6.1"`` (asymmetric,
        δ = 1). For Table 6.1 the linear part uses Fv = Fv⁻ and the positive branch carries the
        viscous difference (Fv⁺ − Fv⁻)·v (SPEC §6), so that the true plant has the identified
        viscous friction in each direction.
        For Table 5.1 the linear part uses Fv = Fv⁻ = 0.0790 and the positive branch carries
        Fv⁺ − Fv⁻; the observer's coefficient 0.0809 is the separate parameter ``Fv_obs``.
    """
    J, Fv = _sym("J", "Fv")
    A = sp.Matrix([[0, 1], [0, -Fv / J]])
    B = sp.Matrix([[0], [1 / J]])
    C = sp.Matrix([[1, 0]])
    E = sp.Matrix([[0, 1]])
    common = dict(A=A, B=B, C=C, E=E, state_names=("angle [rad]", "rate [rad/s]"),
                  output_names=("angle [rad]",), positive=("J",))
    if table == "4.1":
        params = {"J": 0.0260, "Fv": 0.0710, "Fc": 0.4195, "Fs": 0.5005, "vs": 0.1500, "delta": 2.0}
        return FrictionalPlant(name="rotating-arm-4.1", params=params, friction=_stribeck(),
                               units=_ARM_UNITS, description="rotating arm, Table 4.1 (thesis §4.2)", **common)
    if table in ("5.1", "6.1"):
        if table == "5.1":
            values = {"J": 0.026, "Fv": 0.0790, "Fv_obs": 0.0809,
                      "Fs_p": 0.5735, "Fc_p": 0.3990, "vs_p": 0.0688, "Fv_p": 0.0828,
                      "Fs_n": 0.5123, "Fc_n": 0.3887, "vs_n": 0.0817, "Fv_n": 0.0790}
        else:
            values = {"J": 0.026, "Fv": 0.079,
                      "Fs_p": 0.57, "Fc_p": 0.39, "vs_p": 0.07, "Fv_p": 0.082,
                      "Fs_n": 0.51, "Fc_n": 0.38, "vs_n": 0.08, "Fv_n": 0.079}
        values.update({"delta_p": 1.0, "delta_n": 1.0})
        # Branch viscous terms are what the linear part does not already hold.
        values["dFv_p"] = values["Fv_p"] - values["Fv"]
        values["dFv_n"] = values["Fv_n"] - values["Fv"]
        spec = FrictionSpec("asymmetric",
                            positive=_stribeck("_p", Fv="dFv_p"),
                            negative=_stribeck("_n", Fv="dFv_n"))
        units = {k: _ARM_UNITS.get(k.split("_")[0].lstrip("d"), "") for k in values}
        return FrictionalPlant(name=f"rotating-arm-{table}", params=values, friction=spec, units=units,
                               description=f"rotating arm, Table {table} (thesis §{table[0]})", **common)
    raise ValueError(f"table: unknown rotating-arm parameter set {table!r} (choose 4.1, 5.1 or 6.1)")


def flexible_servo() -> FrictionalPlant:
    """Flexible servo of §3.2 [3.1]: x = [link pos, motor pos, link vel, motor vel] (Table 3.1).

    Coulomb friction on the motor; at rest the external force is Fex = u + K(x1 − x2) [3.2].
    """
    Jl, Jm, K, Dl, Dm = _sym("Jl", "Jm", "K", "Dl", "Dm")
    A = sp.Matrix([[0, 0, 1, 0], [0, 0, 0, 1],
                   [-K / Jl, K / Jl, -Dl / Jl, 0],
                   [K / Jm, -K / Jm, 0, -Dm / Jm]])
    B = sp.Matrix([[0], [0], [0], [1 / Jm]])
    C = sp.Matrix([[1, 0, 0, 0], [0, 0, 1, 0]])
    E = sp.Matrix([[0, 0, 0, 1]])
    params = {"Jl": 6.0e-5, "Jm": 2.2e-5, "K": 4.0e-4, "Dl": 3.0e-5, "Dm": 3.0e-5, "Fc": 5.0e-4}
    units = {"Jl": "kg·m²", "Jm": "kg·m²", "K": "N·m/rad", "Dl": "N·m·s/rad", "Dm": "N·m·s/rad", "Fc": "N·m"}
    return FrictionalPlant(
        name="flexible-servo", A=A, B=B, C=C, E=E, params=params, friction=FrictionSpec("coulomb", {"Fc": "Fc"}),
        units=units, state_names=("link pos [rad]", "motor pos [rad]", "link vel [rad/s]", "motor vel [rad/s]"),
        output_names=("link pos [rad]", "link vel [rad/s]"), positive=("Jl", "Jm", "K"),
        description="flexible servo, Table 3.1 (thesis §3.2, [3.1])")


_FURUTA_PARAMS = {"I0": 0.026, "L0": 0.25, "J1": 0.0062, "m1": 0.207, "l1": 0.3, "g": 9.8, "D": 0.08,
                  "Fs": 0.54, "Fc": 0.385, "delta": 1.0, "vs": 0.075}
_FURUTA_UNITS = {"I0": "kg·m²", "L0": "m", "J1": "kg·m²", "m1": "kg", "l1": "m", "g": "m/s²",
                 "D": "N·m·s/rad", "Fs": "N·m", "Fc": "N·m", "delta": "1", "vs": "rad/s"}


@lru_cache(maxsize=1)
def furuta_lagrangian() -> tuple[sp.ImmutableMatrix, sp.ImmutableMatrix]:
    """Derive the Furuta pendulum from its Lagrangian and linearise it about upright.

    Uses :mod:`sympy.physics.mechanics`: the arm (inertia I0 about the vertical axis, length L0)
    turns by θ0; the pendulum (mass m1, centre of mass at l1 from the pivot, inertia J1 about its
    centre of mass, perpendicular to its axis) swings by θ1 from upright in the plane normal to the
    arm. The motor torque u and the arm's viscous torque −D·θ̇0 act on θ0. Returns the linear
    ``(A, B)`` in x = [θ0, θ̇0, θ1, θ̇1].
    """
    from sympy.physics.mechanics import (LagrangesMethod, Particle, Point, ReferenceFrame, RigidBody,
                                         dynamicsymbols, inertia)

    I0, L0, J1, m1, l1, g, D = _sym("I0", "L0", "J1", "m1", "l1", "g", "D")
    u = sp.Symbol("u", real=True)
    th0, th1 = dynamicsymbols("theta0 theta1")
    dth0, dth1 = dynamicsymbols("theta0 theta1", 1)
    N = ReferenceFrame("N")
    arm = N.orientnew("arm", "Axis", [th0, N.z])          # arm along arm.x
    pend = arm.orientnew("pend", "Axis", [-th1, arm.x])   # pendulum axis pend.z, upright at θ1 = 0
    O = Point("O")
    O.set_vel(N, 0)
    tip = O.locatenew("tip", L0 * arm.x)
    tip.v2pt_theory(O, N, arm)
    com = tip.locatenew("com", l1 * pend.z)
    com.v2pt_theory(tip, N, pend)
    arm_body = RigidBody("arm", O, arm, sp.Integer(0), (inertia(arm, 0, 0, I0), O))
    pend_body = RigidBody("pend", com, pend, m1, (inertia(pend, J1, J1, 0), com))
    arm_body.potential_energy = 0
    pend_body.potential_energy = m1 * g * l1 * sp.cos(th1)
    from sympy.physics.mechanics import Lagrangian
    Lag = Lagrangian(N, arm_body, pend_body)
    forces = [(arm, (u - D * dth0) * N.z)]
    lm = LagrangesMethod(Lag, [th0, th1], forcelist=forces, frame=N)
    lm.form_lagranges_equations()
    # State-space form: M(q) q̈ = f(q, q̇, u); linearise about θ = θ̇ = 0, u = 0.
    M = lm.mass_matrix
    rhs = lm.forcing
    qdd = M.LUsolve(rhs)
    x = [th0, dth0, th1, dth1]
    xs = sp.symbols("x1:5", real=True)
    f = sp.Matrix([dth0, qdd[0], dth1, qdd[1]])
    sub_q = {dth0: xs[1], dth1: xs[3], th0: xs[0], th1: xs[2]}
    f = f.subs(sub_q)
    at0 = {s: 0 for s in xs} | {u: 0}
    Amat = sp.simplify(f.jacobian(xs).subs(at0))
    Bmat = sp.simplify(f.diff(u).subs(at0))
    return sp.ImmutableMatrix(Amat), sp.ImmutableMatrix(Bmat)


def furuta(printed: bool = True) -> FrictionalPlant:
    """Furuta pendulum of §3.3 [3.8] linearised about upright, Stribeck friction on the arm [3.9].

    Parameters
    ----------
    printed
        ``True``: A exactly as the thesis prints it (without the (4,2) entry D·m1·l1·L0/D0 that
        the arm's viscous torque produces through the same port as u; SPEC §6). ``False``: A and B
        derived from the Lagrangian (:func:`furuta_lagrangian`).
    """
    I0, L0, J1, m1, l1, g, D = _sym("I0", "L0", "J1", "m1", "l1", "g", "D")
    D0 = I0 * (J1 + m1 * l1**2) + J1 * m1 * L0**2
    if printed:
        A = sp.Matrix([[0, 1, 0, 0],
                       [0, -D * (J1 + m1 * l1**2) / D0, -m1**2 * l1**2 * L0 * g / D0, 0],
                       [0, 0, 0, 1],
                       [0, 0, (I0 + m1 * L0**2) * m1 * l1 * g / D0, 0]])
        B = sp.Matrix([[0], [(J1 + m1 * l1**2) / D0], [0], [-m1 * l1 * L0 / D0]])
        name, desc = "furuta-printed", "Furuta pendulum, A as printed in the thesis [3.8]"
    else:
        A, B = furuta_lagrangian()
        name, desc = "furuta", "Furuta pendulum derived from its Lagrangian (sympy.physics.mechanics)"
    C = sp.Matrix([[1, 0, 0, 0], [0, 0, 1, 0]])
    E = sp.Matrix([[0, 1, 0, 0]])
    return FrictionalPlant(
        name=name, A=A, B=B, C=C, E=E, params=_FURUTA_PARAMS, units=_FURUTA_UNITS,
        friction=FrictionSpec("stribeck-exp", {"Fc": "Fc", "Fs": "Fs", "vs": "vs", "delta": "delta"}),
        state_names=("arm angle [rad]", "arm rate [rad/s]", "pendulum angle [rad]", "pendulum rate [rad/s]"),
        output_names=("arm angle [rad]", "pendulum angle [rad]"),
        positive=("I0", "L0", "J1", "m1", "l1", "g"), description=desc)


def two_mass_drive(measured: str = "motor") -> FrictionalPlant:
    """Two-mass drive (beyond the thesis): motor Jm with Stribeck friction, shaft (ks, cs), load Jl.

    x = [motor pos, load pos, motor vel, load vel]; the torque u and the friction act on the
    motor. ``measured="motor"`` (collocated) or ``"load"`` (non-collocated: CB = 0 and CAB = 0
    relative to the friction port, so no observer of the SPR design exists, SPEC §4).
    """
    Jm, Jl, ks, cs, Fvm = _sym("Jm", "Jl", "ks", "cs", "Fvm")
    A = sp.Matrix([[0, 0, 1, 0], [0, 0, 0, 1],
                   [-ks / Jm, ks / Jm, -(cs + Fvm) / Jm, cs / Jm],
                   [ks / Jl, -ks / Jl, cs / Jl, -cs / Jl]])
    B = sp.Matrix([[0], [0], [1 / Jm], [0]])
    E = sp.Matrix([[0, 0, 1, 0]])
    if measured == "motor":
        C, name, out = sp.Matrix([[1, 0, 0, 0]]), "two-mass-drive", ("motor pos [rad]",)
    elif measured == "load":
        C, name, out = sp.Matrix([[0, 1, 0, 0]]), "two-mass-drive-load", ("load pos [rad]",)
    else:
        raise ValueError(f"measured: expected 'motor' or 'load', got {measured!r}")
    params = {"Jm": 0.01, "Jl": 0.03, "ks": 20.0, "cs": 0.05, "Fvm": 0.01,
              "Fc": 0.3, "Fs": 0.4, "vs": 0.1, "delta": 2.0}
    units = {"Jm": "kg·m²", "Jl": "kg·m²", "ks": "N·m/rad", "cs": "N·m·s/rad", "Fvm": "N·m·s/rad",
             "Fc": "N·m", "Fs": "N·m", "vs": "rad/s", "delta": "1"}
    return FrictionalPlant(
        name=name, A=A, B=B, C=C, E=E, params=params, units=units,
        friction=FrictionSpec("stribeck-exp", {"Fc": "Fc", "Fs": "Fs", "vs": "vs", "delta": "delta"}),
        state_names=("motor pos [rad]", "load pos [rad]", "motor vel [rad/s]", "load vel [rad/s]"),
        output_names=out, positive=("Jm", "Jl", "ks"),
        description=f"two-mass drive, {measured} position measured (beyond the thesis)")


def two_contact_stage() -> FrictionalPlant:
    """Two carriages (m1, m2) coupled by a spring k, each on its own frictional guide (SPEC §2).

    x = [p1, p2, v1, v2]; the force u acts on carriage 1; both positions are measured.
    Friction: exponential Stribeck on each guide (p = 2 contacts).
    """
    m1, m2, k, c1, c2 = _sym("m1", "m2", "k", "c1", "c2")
    A = sp.Matrix([[0, 0, 1, 0], [0, 0, 0, 1],
                   [-k / m1, k / m1, -c1 / m1, 0],
                   [k / m2, -k / m2, 0, -c2 / m2]])
    B = sp.Matrix([[0], [0], [1 / m1], [0]])
    Bf = sp.Matrix([[0, 0], [0, 0], [1 / m1, 0], [0, 1 / m2]])
    Ef = sp.Matrix([[0, 0, 1, 0], [0, 0, 0, 1]])
    C = sp.Matrix([[1, 0, 0, 0], [0, 1, 0, 0]])
    params = {"m1": 1.0, "m2": 0.5, "k": 200.0, "c1": 2.0, "c2": 1.0,
              "Fc1": 1.0, "Fs1": 1.5, "vs1": 0.01, "delta1": 2.0,
              "Fc2": 0.5, "Fs2": 0.7, "vs2": 0.02, "delta2": 1.0}
    spec1 = FrictionSpec("stribeck-exp", {"Fc": "Fc1", "Fs": "Fs1", "vs": "vs1", "delta": "delta1"})
    spec2 = FrictionSpec("stribeck-exp", {"Fc": "Fc2", "Fs": "Fs2", "vs": "vs2", "delta": "delta2"})
    return FrictionalPlant(
        name="two-contact-stage", A=A, B=B, C=C, E=Ef[0, :], params=params, friction=spec1,
        Bf=Bf, Ef=Ef, frictions=(spec1, spec2), positive=("m1", "m2", "k"),
        state_names=("p1 [m]", "p2 [m]", "v1 [m/s]", "v2 [m/s]"), output_names=("p1 [m]", "p2 [m]"),
        units={"m1": "kg", "m2": "kg", "k": "N/m", "c1": "N·s/m", "c2": "N·s/m"},
        description="two carriages with one frictional guide each (p = 2 contacts, SPEC §2)")


PLANTS: dict[str, Callable[[], FrictionalPlant]] = {
    "rotating-arm-4.1": lambda: rotating_arm("4.1"),
    "rotating-arm-5.1": lambda: rotating_arm("5.1"),
    "rotating-arm-6.1": lambda: rotating_arm("6.1"),
    "flexible-servo": flexible_servo,
    "furuta-printed": lambda: furuta(printed=True),
    "furuta": lambda: furuta(printed=False),
    "two-mass-drive": lambda: two_mass_drive("motor"),
    "two-mass-drive-load": lambda: two_mass_drive("load"),
    "two-contact-stage": two_contact_stage,
}


def plant_names() -> list[str]:
    """Names of the library plants."""
    return list(PLANTS)


def get_plant(name: str) -> FrictionalPlant:
    """The library plant called ``name``; one-line error listing the choices otherwise."""
    try:
        return PLANTS[name]()
    except KeyError:
        raise PlantError(f"plant: unknown plant {name!r} (choose from {', '.join(PLANTS)})") from None
    except TypeError:   # an unhashable name (a list, a dict)
        raise PlantError(f"plant: expected a plant name, got {type(name).__name__}") from None

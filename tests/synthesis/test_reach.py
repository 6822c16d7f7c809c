"""Targets the plant can reach: the fixed modes of an S5 observer design (kyp.decay_bound).

On the motor-encoder two-mass drive (friction on the motor, library ``two-mass-drive``) the
load's antiresonance with the motor held, J_l s² + c_s s + k_s = 0, is a zero of
(A, B, [C; E]) that no (L, k) moves, so no certificate decays faster than c_s/(2 J_l).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.errors import EXIT_INPUT
from workbench.models.library import get_plant
from workbench.synthesis import SynthesisError
from workbench.synthesis.kyp import decay_bound, synthesize_observer

P = get_plant("two-mass-drive")
NUM = P.numeric()
LAM = NUM.friction.sector_bound()
JL, CS, KS = P.params["Jl"], P.params["cs"], P.params["ks"]
#: closed form of the fixed zeros: s = −c_s/(2J_l) ± j·√(k_s/J_l − (c_s/2J_l)²)
RE = CS / (2 * JL)
IM = math.sqrt(KS / JL - RE ** 2)


def test_two_mass_drive_fixed_modes_are_the_load_antiresonance():
    b = decay_bound(NUM.A, NUM.B, NUM.C, NUM.E)
    assert b.bound == pytest.approx(RE, rel=1e-9)        # generalised eigenvalues, ~1e-14 seen
    assert sorted(abs(z.imag) for z in b.modes) == pytest.approx([IM, IM], rel=1e-9)
    assert "25.81j" in b.describe()


def test_the_arm_has_no_fixed_mode():
    arm = get_plant("rotating-arm-6.1").numeric()
    assert decay_bound(arm.A, arm.B, arm.C, arm.E).bound == math.inf


def test_unreachable_target_is_refused_with_the_bound_and_the_modes():
    with pytest.raises(SynthesisError) as exc:
        synthesize_observer(NUM.A, NUM.B, NUM.C, NUM.E, LAM, decay=6.0, n_freq=600)
    e = exc.value
    assert e.kind == "input" and e.exit_code == EXIT_INPUT
    assert "out of reach" in str(e) and "0.8333" in str(e) and "25.81j" in str(e)
    assert e.details["decay_bound"] == pytest.approx(RE)


@pytest.mark.parametrize("kw", [{"decay": 0.3}, {"objective": "max-decay"}, {"objective": "min-gain", "decay": 0.5}])
def test_every_certified_decay_respects_the_bound(kw):
    d = synthesize_observer(NUM.A, NUM.B, NUM.C, NUM.E, LAM, n_freq=600, **kw)
    assert d.certificate.passed
    assert d.decay_rate <= RE * (1 + 1e-9)
    assert d.bounds["decay_bound"] == pytest.approx(RE)
    if kw.get("objective") == "max-decay":
        assert d.decay_rate > 0.9 * RE   # the bound is (nearly) attained: the plant limits, not a gain bound


def test_a_fixed_mode_on_the_imaginary_axis_is_refused_structurally():
    num = P.numeric(cs=0.0)   # undamped shaft: the antiresonance sits on the jω axis
    with pytest.raises(SynthesisError) as exc:
        synthesize_observer(num.A, num.B, num.C, num.E, num.friction.sector_bound(), n_freq=600)
    assert exc.value.kind == "structural" and "fixed mode" in str(exc.value)


def test_cli_refuses_an_unreachable_decay_with_exit_2(tmp_path):
    # `workbench synthesize SCENARIO --decay 6` on a motor-encoder two-mass drive: docs/cli.md's
    # exit 2 (invalid input or infeasible design), one line on stderr naming the bound and the modes
    import os
    import subprocess
    import sys
    import pathlib

    from tests.verify.simulation.test_horizon import TWO_MASS

    toml = tmp_path / "two-mass.toml"
    toml.write_text(TWO_MASS)
    exe = pathlib.Path(sys.executable).with_name("workbench")
    env = os.environ | {"WORKBENCH_QUICK": "1"}
    p = subprocess.run([str(exe), "synthesize", str(toml), "--decay", "6"], capture_output=True, text=True,
                       timeout=300, env=env)
    assert p.returncode == 2, p.stderr
    err = p.stderr.strip().splitlines()
    assert len(err) == 1 and "out of reach" in err[0] and "0.8333" in err[0] and "25.81j" in err[0]

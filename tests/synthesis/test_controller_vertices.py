"""The controller LMI of a robust design leaves out plants equal to one before them (the corners
of a box that differ only in friction parameters have the same A, B): the same program, so the
same N to the bit as with each distinct plant once, and still checked at every vertex given."""
from __future__ import annotations

import numpy as np

from workbench.synthesis.controller import lmi_controller

#: the §6.5 arm's form x = [q, q̇]: A = [[0, 1], [0, −Fv/J]], B = [0, 1/J]ᵀ (J = 0.026, Fv = 0.079)
J, FV = 0.026, 0.079
A = np.array([[0.0, 1.0], [0.0, -FV / J]])
B = np.array([[0.0], [1.0 / J]])
A2 = np.array([[0.0, 1.0], [0.0, -1.1 * FV / J]])
B2 = np.array([[0.0], [1.0 / (0.9 * J)]])


def test_repeated_vertices_give_the_design_of_the_distinct_ones():
    once = lmi_controller(A, B, decay=1.0, vertices=[(A2, B2)])
    many = lmi_controller(A, B, decay=1.0, vertices=[(A, B), (A2, B2), (A2.copy(), B2.copy()), (A, B)] * 8)
    assert np.array_equal(once.N, many.N)
    # every given vertex is checked (nominal + 32)
    assert sum(1 for c in many.checks if c.name.startswith("controller_hurwitz")) == 33
    assert all(c.passed for c in many.checks)

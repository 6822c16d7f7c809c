"""``FrictionalPlant.numeric_each`` (the robust synthesis's vertex builds) gives what
``numeric`` gives at each point, to the bit, and refuses the same point with the same error."""
from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import PlantError
from workbench.models.library import get_plant
from workbench.synthesis.design import box_vertices, static_excess_pairs


def _same(a, b) -> None:
    for name in ("A", "B", "C", "E", "Bf", "Ef"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and np.array_equal(x, y) and x.tobytes() == y.tobytes(), name
    assert dict(a.params) == dict(b.params)
    assert len(a.frictions) == len(b.frictions)
    for la, lb in zip(a.frictions, b.frictions):
        assert la == lb and la.sector_bound() == lb.sector_bound()


@pytest.mark.parametrize("name", ["rotating-arm-6.1", "two-contact-stage", "two-mass-drive"])
def test_numeric_each_equals_numeric_at_every_corner(name):
    plant = get_plant(name)
    corners = box_vertices(plant.values(), 10.0, pairs=static_excess_pairs(plant))[:256]
    built = list(plant.numeric_each(corners))
    assert len(built) == len(corners)
    for corner, num in zip(corners, built):
        _same(num, plant.numeric(**corner))
    # every plant has arrays of its own (neighbouring corners share the matrices' parameters):
    # changing one changes no other
    built[0].A[0, 0] += 1.0
    assert all(np.array_equal(b.A, plant.numeric(**c).A) for b, c in zip(built[1:], corners[1:]))


def test_numeric_each_refuses_the_point_numeric_refuses():
    plant = get_plant("rotating-arm-6.1")
    points = [{"J": 0.03}, {"J": 0.03, "Fs_p": 0.6}, {"J": -0.03}]
    it = plant.numeric_each(points)
    next(it), next(it)
    with pytest.raises(PlantError) as each:
        next(it)
    with pytest.raises(PlantError) as single:
        plant.numeric(J=-0.03)
    assert str(each.value) == str(single.value)

"""The robust design's parameter box (``synthesis.design.box_vertices``) keeps every vertex a
physical friction law: the static level never below the Coulomb level."""
from __future__ import annotations

from workbench.models.library import get_plant
from workbench.synthesis.design import box_vertices, static_excess_pairs


def test_robust_vertices_keep_static_above_coulomb():
    """The robust box moves Fs through its excess over Fc, so no vertex or sample has Fs < Fc
    (a box that moved Fs and Fc independently by ±20 % about the 6.5 arm's values gives
    Fs_n = 0.408 < Fc_n = 0.456)."""
    plant = get_plant("rotating-arm-6.1")
    pairs = static_excess_pairs(plant)
    assert ("Fs_p", "Fc_p") in pairs and ("Fs_n", "Fc_n") in pairs
    nominal = dict(plant.params)
    names = ["Fs_p", "Fc_p", "Fs_n", "Fc_n"]
    verts = box_vertices(nominal, 40.0, names, pairs)
    assert len(verts) == 16
    for v in verts:
        assert v["Fs_p"] >= v["Fc_p"] and v["Fs_n"] >= v["Fc_n"]
    # the corners still span the box: Fc at ±40 %, the excess Fs − Fc at ±40 %
    fc = sorted({round(v["Fc_n"], 12) for v in verts})
    assert fc == [round(nominal["Fc_n"] * 0.6, 12), round(nominal["Fc_n"] * 1.4, 12)]
    ex = sorted({round(v["Fs_n"] - v["Fc_n"], 12) for v in verts})
    d = nominal["Fs_n"] - nominal["Fc_n"]
    assert ex == [round(d * 0.6, 12), round(d * 1.4, 12)]

"""Where the EMPS record lives: ``$WORKBENCH_EMPS_DIR`` or ``../shared/data/emps`` next to the
repository (a data file: never committed); tests skip with the reason when it is absent."""
from __future__ import annotations

import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
FILE = "DATA_EMPS_training.mat"
#: the columns of the EMPS file and its force-per-volt variable (data README)
COLUMNS = "t=t,position=qm,input=vir,reference=qg"
GAIN = "gtau"


def emps_path() -> pathlib.Path:
    cands = [pathlib.Path(os.environ["WORKBENCH_EMPS_DIR"])] if os.environ.get("WORKBENCH_EMPS_DIR") else []
    cands += [ROOT.parent / "shared" / "data" / "emps", ROOT.parents[1] / "shared" / "data" / "emps",
              pathlib.Path("/work/shared/data/emps")]
    for c in cands:
        if (c / FILE).is_file():
            return c / FILE
    pytest.skip(f"EMPS record {FILE} not found (looked in {', '.join(map(str, cands))}; "
                "set WORKBENCH_EMPS_DIR to its folder)")

"""Benchmark: ``identify`` on the EMPS record against the benchmark's own IDIM-LS procedure.

Case: the EMPS training record (24 841 samples at 1 kHz; ``$WORKBENCH_EMPS_DIR`` or
``../shared/data/emps``; the entry is skipped when the file is absent).

Baseline: the reference method as the data README describes it — position filtered by a
4th-order zero-phase Butterworth at 100 Hz, central differences, one linear least-squares solve
of F = M·a + Fv·v + Fc·sign(v) + offset, no intervals — in plain NumPy/SciPy.

Ours: ``workbench.identify.identify(record)`` with the defaults (cutoff from the data, exclusion
window, Stribeck laws tried and rejected, the reference-instrumented fit, AR-model intervals), the record loaded
once beforehand (loading is not timed in either). Best of three runs for both; the first call
(imports) is excluded.

Accuracy: the largest relative difference of M, Fv, Fc, offset from the published IDIM-LS values
(95.1089, 203.5034, 20.3935, −3.1648), for both.
"""
from __future__ import annotations

import os
import pathlib
import time

import numpy as np

PUBLISHED = {"J": 95.1089, "Fv": 203.5034, "Fc": 20.3935, "offset": -3.1648}


def _path() -> pathlib.Path | None:
    root = pathlib.Path(__file__).resolve().parents[1]
    cands = ([pathlib.Path(os.environ["WORKBENCH_EMPS_DIR"])] if os.environ.get("WORKBENCH_EMPS_DIR") else []) + [
        root.parent / "shared" / "data" / "emps", root.parents[1] / "shared" / "data" / "emps"]
    for c in cands:
        if (c / "DATA_EMPS_training.mat").is_file():
            return c / "DATA_EMPS_training.mat"
    return None


def _baseline(t: np.ndarray, q: np.ndarray, u: np.ndarray) -> dict[str, float]:
    import scipy.signal

    fs = 1.0 / np.median(np.diff(t))
    b, a = scipy.signal.butter(4, 100.0 / (0.5 * fs))
    qf = scipy.signal.filtfilt(b, a, q)
    v = np.gradient(qf, 1 / fs)
    acc = np.gradient(v, 1 / fs)
    sl = slice(50, -50)
    X = np.column_stack([acc, v, np.sign(v), np.ones_like(v)])[sl]
    th = np.linalg.lstsq(X, u[sl], rcond=None)[0]
    return dict(zip(("J", "Fv", "Fc", "offset"), map(float, th)))


def _err(vals: dict[str, float]) -> float:
    return max(abs(vals[k] / v - 1.0) for k, v in PUBLISHED.items())


def run() -> list[dict]:
    path = _path()
    if path is None:
        print("bench_identify: EMPS record not found, skipped")
        return []
    from workbench.identify import identify, load_record

    rec = load_record(path, "t=t,position=qm,input=vir,reference=qg", "gtau")
    res = identify(rec)                       # warm-up: imports
    _baseline(rec.t, rec.position, rec.force)
    ours, base = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        res = identify(rec)
        ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        bv = _baseline(rec.t, rec.position, rec.force)
        base.append(time.perf_counter() - t0)
    mine = {k: res.value(k) for k in PUBLISHED}
    t_o, t_b = min(ours), min(base)
    return [{"name": "identify EMPS (IDIM-IV + AR intervals + Stribeck tries)", "baseline": "EMPS reference IDIM-LS (no CI)",
             "time_s": t_o, "baseline_time_s": t_b, "ratio": t_b / t_o,
             "accuracy": f"max rel. dev. from published: ours {_err(mine):.2%}, baseline {_err(bv):.2%}; "
                         f"law {res.law}, goal < 15 s"}]

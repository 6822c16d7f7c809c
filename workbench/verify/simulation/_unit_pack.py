"""The packed array ``P`` of the p-contact unit encoding, built in plain NumPy.

:mod:`workbench.verify.simulation._units` holds the numba kernels of the unit encoding and reads
``P`` (its ``unpack``); :func:`pack` writes it. It lives here, apart from the kernels, so that the
engines that pack a loop (``ClosedLoop.packed_multi``, the p-contact run of ``multi.py``) need no
numba import when the kernels come from the compiled module (:mod:`workbench.verify.simulation.aot`).
``_units.pack`` is this function.
"""
from __future__ import annotations

import numpy as np

__all__ = ["pack"]


def pack(A, R, Bc, Hr, RA, RB, LW, UP, GS):
    """Pack the unit tables into the one float64 array ``P`` every kernel entry point of
    ``_units`` takes.

    Rows: A (nz), R, Bc, Hr, RA, RB (U each), the law rows LW (2U, the (U, 2, 6) laws row by
    row), UP (U), then GS with nz and U appended. Calls between compiled functions cost per array
    argument (reference counts), so the hot path (field, guards) indexes P directly and the
    per-event logic takes the views of ``_units.unpack`` once per chunk.

    Parameters
    ----------
    A : (nz, nz) array
        Closed-loop state matrix.
    R, Bc, Hr, RA : (U, nz) arrays
        Per unit: the surface row r, the input column β, the held-value row h and r·A.
    RB : (U, U) array
        r·β of every pair of units.
    LW : (U, 2, 6) array
        The friction law rows of each unit (positive and negative branch).
    UP : (U, NUP) array
        The unit table (columns ``_units.UP_*``); its width is ``_units.NUP``.
    GS : (NGS,) array
        The global scalars (``_units.GS_*``); its length is ``_units.NGS``.

    Returns
    -------
    (nz + 8U + 1, max(nz, U, 6, NUP, NGS + 2)) float64 array
        The packed tables (zero-padded), last row GS, then nz and U.

    Examples
    --------
    >>> import numpy as np
    >>> U, nz = 1, 2
    >>> P = pack(np.eye(nz), np.ones((U, nz)), np.ones((U, nz)), np.zeros((U, nz)), np.ones((U, nz)),
    ...          np.ones((U, U)), np.zeros((U, 2, 6)), np.zeros((U, 10)), np.zeros(6))
    >>> P.shape, P[-1, 6:8].tolist()
    ((11, 10), [2.0, 1.0])
    """
    A = np.asarray(A, dtype=np.float64)
    nz = A.shape[0]
    U = np.asarray(R).shape[0]
    UP = np.asarray(UP, dtype=np.float64).reshape(U, -1)
    GS = np.asarray(GS, dtype=np.float64).reshape(-1)
    nup, ngs = UP.shape[1], GS.shape[0]
    width = max(nz, U, 6, nup, ngs + 2)
    P = np.zeros((nz + 8 * U + 1, width))
    P[:nz, :nz] = A
    for k, X in enumerate((R, Bc, Hr, RA)):
        P[nz + k * U:nz + (k + 1) * U, :nz] = np.asarray(X, dtype=np.float64).reshape(U, nz)
    P[nz + 4 * U:nz + 5 * U, :U] = np.asarray(RB, dtype=np.float64).reshape(U, U)
    P[nz + 5 * U:nz + 7 * U, :6] = np.asarray(LW, dtype=np.float64).reshape(2 * U, 6)
    P[nz + 7 * U:nz + 8 * U, :nup] = UP
    P[-1, :ngs] = GS
    P[-1, ngs] = nz
    P[-1, ngs + 1] = U
    return P

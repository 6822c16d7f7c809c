"""The defaults of synthesis, in one place (NumPy only, cheap to import: the CLI's option
defaults read them).

Examples
--------
>>> from workbench.synthesis.defaults import DEFAULT_OBJECTIVE, default_decay_rate
>>> DEFAULT_OBJECTIVE
'min-gain'
"""
from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["DEFAULT_OBJECTIVE", "default_decay_rate"]

#: The objective of every synthesis entry point when none is given: :func:`synthesize`,
#: ``workbench.pipeline.synthesize_gains`` / ``synthesize_and_verify`` and the CLI's ``synthesize``
#: and ``synthesize-and-verify`` (the smallest certified gains for the decay of
#: :func:`default_decay_rate`).
DEFAULT_OBJECTIVE = "min-gain"


def default_decay_rate(A: Any, B: Any, N: Any) -> float:
    """The observer decay the ``min-gain`` objective certifies when none is given [1/s]: half the
    slowest controller rate, 0.5·min|Re λ(A + B N)|.

    The observer error then dies out at least about as fast as the controlled transient, and
    ``min-gain`` keeps the gains as small as that allows (SPEC §4: the attainable decay is
    unbounded unless the gains are bounded, so a decay target plus gain minimisation is the
    well-posed form of "a good observer").

    Examples
    --------
    >>> default_decay_rate([[0, 1], [0, 0]], [[0], [1]], [[-4, -5]])  # poles -1, -4
    0.5
    """
    A, B, N = (np.asarray(x, dtype=float) for x in (A, B, N))
    eig = np.linalg.eigvals(A + B.reshape(A.shape[0], -1) @ N.reshape(-1, A.shape[0]))
    return float(0.5 * np.min(np.abs(eig.real)))

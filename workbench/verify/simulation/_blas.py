"""Numba's start-up without the import of the whole ``scipy.linalg`` (~0.25 s per process).

Hand-written (no library does this). At its first compilation or cache load in a process numba
checks that BLAS is there by importing ``scipy.linalg.cython_blas``
(``numba.np.linalg.ensure_blas``, run when ``numba.np.arraymath`` is imported). Importing a
submodule first runs its package: with SciPy 1.17 ``scipy.linalg/__init__`` loads the array-API
layer, which clones the numpy namespace and so imports ``numpy.testing``, ``numpy.f2py``,
``numpy.ma``, ``numpy.random``, ... — about a quarter of a warm ``workbench simulate``. The
compiled simulator calls no BLAS at all.

:func:`preload_cython_blas` loads that one extension module from its file (an ordinary
``importlib`` extension-module load, as the import system would do it) and registers it under
its name in ``sys.modules`` without running its package: numba's check then finds it there, and
numba's C helpers, which fetch BLAS function pointers from the same module, get the same
module. ``import scipy.linalg`` later works as usual (the package runs then, and a
``from scipy.linalg import cython_blas`` gets the loaded module). When anything is unusual —
scipy missing, ``scipy.linalg`` or the module already imported, no such file, a load error — it
does nothing, and numba imports ``scipy.linalg`` as before.
"""
from __future__ import annotations

import importlib.machinery
import importlib.util
import pathlib
import sys

__all__ = ["preload_cython_blas"]

_NAME = "scipy.linalg.cython_blas"


def preload_cython_blas() -> bool:
    """Load ``scipy.linalg.cython_blas`` without its package; True when this call loaded it."""
    if _NAME in sys.modules or "scipy.linalg" in sys.modules:
        return False
    try:
        spec = importlib.util.find_spec("scipy")     # a top-level spec: scipy is not imported
        if spec is None or not spec.submodule_search_locations:
            return False
        folder = pathlib.Path(next(iter(spec.submodule_search_locations))) / "linalg"
        files = [folder / f"cython_blas{s}" for s in importlib.machinery.EXTENSION_SUFFIXES]
        path = next((f for f in files if f.is_file()), None)
        if path is None:
            return False
        loader = importlib.machinery.ExtensionFileLoader(_NAME, str(path))
        mod_spec = importlib.util.spec_from_file_location(_NAME, path, loader=loader)
        if mod_spec is None:
            return False
        module = importlib.util.module_from_spec(mod_spec)
        sys.modules[_NAME] = module
        try:
            loader.exec_module(module)
        except BaseException:
            sys.modules.pop(_NAME, None)
            raise
    except Exception:  # noqa: BLE001 - anything unusual: numba imports scipy.linalg itself
        return False
    return True

"""The simulator's kernels compiled ahead of time: load them without importing numba.

The event loop (:func:`workbench.verify.simulation._event_loop.run_chunk`) and the kernels the
one-contact engines call from Python (:mod:`workbench.verify.simulation.simulator`, ``loop``,
``trajectory``) are numba functions of :mod:`workbench.verify.simulation._kernels` and
``_event_loop`` (:class:`JITKernels` gives them under one name). Importing numba and loading its cache of them costs
about as much as a short simulation itself, and the first run after an install compiles them.
:mod:`workbench.verify.simulation.aot_build` (run by ``make install`` / ``make demo``, or
``python -m workbench.verify.simulation.aot_build``) compiles those entry points once, with
``numba.pycc``, into a CPython extension module; :func:`kernels` returns them from that module
when it is present and fresh, and the JIT functions themselves (:class:`JITKernels`) otherwise.

What it holds
    A module ``wbk_<digest>`` (one ``.so``) and its manifest ``wbk_<digest>.json``: the exported
    functions, one symbol per argument-type signature the JIT dispatcher had after the build's
    warm-up runs (no signature is written by hand), and the module-level constants of
    ``_kernels`` (``SC_*``, ``EVENT_NAMES``, ...), so that no constant is defined twice.
Fresh
    ``<digest>`` is the SHA-256 (:func:`source_digest`) of the kernel sources
    (``_kernel*.py``, ``_sampled_kernel.py``, ``_event_loop.py``, ``_units.py``,
    ``models/friction.py`` and the builder),
    the NumPy version and the Python version. The extension module's name contains it, so a module
    built from other sources is never found, and could not be imported under the current name.
Where
    ``$WORKBENCH_AOT_DIR`` when set; else ``__pycache__/aot`` beside this file (written by the
    install), then ``<workbench cache folder>/aot`` (:func:`workbench.cache.cache_dir`, when the
    package folder is not writable).
Off
    ``WORKBENCH_AOT=0`` (or ``false``, ``no``, ``off``): the JIT kernels, as without a build.
Fallback
    A missing, stale or unloadable module: the JIT kernels, with one ``warning:`` line on stderr
    saying why (:func:`workbench.cache.notice`); for a module that was never built only when
    stderr is a terminal (that is the state before any build, and a captured stderr stays as it
    was). A call whose argument types match none of the
    exported signatures, and any kernel that was not exported, run on the JIT (that imports
    numba then); the results are the same, only the start-up is slower.
"""
from __future__ import annotations

import ast
import contextlib
import hashlib
import importlib.machinery
import importlib.util
import json
import os
import pathlib
import sys
from types import ModuleType
from collections.abc import Iterator
from typing import Any, Callable

import numpy as np

__all__ = ["ENV_DIR", "ENV_SWITCH", "ENGINE_MODULES", "JIT_MODULES", "kernels", "jit_kernels", "JITKernels", "source_digest", "module_name",
           "search_dirs", "build_dir", "arg_key", "AOTKernels", "status", "use", "load_compiled"]

#: environment variable naming the folder of the compiled module
ENV_DIR = "WORKBENCH_AOT_DIR"
#: environment variable switching the compiled module off (``0``, ``false``, ``no``, ``off``)
ENV_SWITCH = "WORKBENCH_AOT"
#: the modules whose calls ``K.<name>(...)`` into the kernels are compiled ahead of time
ENGINE_MODULES = ("workbench.verify.simulation.simulator", "workbench.verify.simulation.loop",
                  "workbench.verify.simulation.trajectory")

_HERE = pathlib.Path(__file__).resolve().parent
#: the modules of the JIT kernels, in the order a name is looked up (:class:`JITKernels`)
JIT_MODULES = ("workbench.verify.simulation._kernels", "workbench.verify.simulation._event_loop")
_JIT_MODULE = JIT_MODULES[0]
_JIT: Any = None
_KERNELS: Any = None
_STATUS = "not loaded"
_NOT_BUILT = "the compiled module is not built"


def _sources() -> list[pathlib.Path]:
    pkg = _HERE.parent.parent
    files = sorted(_HERE.glob("_kernel*.py")) + sorted(_HERE.glob("_sampled_kernel*.py"))
    files += [_HERE / "_event_loop.py", _HERE / "_units.py"]
    return files + [pkg / "models" / "friction.py", _HERE / "aot_build.py"]


def source_digest() -> str:
    """The key of a fresh module: SHA-256 (first 20 hex digits) of the kernel sources, the
    NumPy version and the Python version (a change of any misses the built module).

    Examples
    --------
    >>> len(source_digest())
    20
    """
    h = hashlib.sha256()
    for path in _sources():
        h.update(path.name.encode())
        try:
            h.update(path.read_bytes())
        except OSError:
            h.update(b"<missing>")
    h.update(f"numpy {np.__version__} python {sys.version} {sys.platform}".encode())
    return h.hexdigest()[:20]


def module_name(digest: str | None = None) -> str:
    """The extension module's name for ``digest`` (default: the current sources')."""
    return f"wbk_{digest or source_digest()}"


def enabled() -> bool:
    """False when ``WORKBENCH_AOT`` switches the compiled module off."""
    return os.environ.get(ENV_SWITCH, "1").strip().lower() not in ("0", "false", "no", "off")


def search_dirs() -> list[pathlib.Path]:
    """The folders searched for the compiled module, in order."""
    env = os.environ.get(ENV_DIR)
    if env:
        return [pathlib.Path(env)]
    from workbench.cache import cache_dir

    return [_HERE / "__pycache__" / "aot", cache_dir() / "aot"]


def build_dir() -> pathlib.Path:
    """The folder the build writes to: the first of :func:`search_dirs` that can be written."""
    dirs = search_dirs()
    for d in dirs:
        try:
            d.mkdir(parents=True, exist_ok=True)
            probe = d / f".probe-{os.getpid()}"
            probe.write_bytes(b"")
            probe.unlink()
            return d
        except OSError:
            continue
    return dirs[0]


def arg_key(value: Any) -> Any:
    """The numba type of an argument as a plain tuple or string, as :mod:`aot_build` writes it
    into the manifest from the dispatcher's signature: an array gives (dtype, ndim, layout,
    read-only); a bool ``"bool"``, an int ``"int64"``, a float ``"float64"``, None ``"none"``.

    Examples
    --------
    >>> import numpy as np
    >>> arg_key(np.zeros((2, 3))), arg_key(3), arg_key(None)
    (('float64', 2, 'C', False), 'int64', 'none')
    """
    if isinstance(value, np.ndarray):
        flags = value.flags
        layout = "C" if flags.c_contiguous else ("F" if flags.f_contiguous else "A")
        return (value.dtype.name, value.ndim, layout, not flags.writeable)
    if value is None:
        return "none"
    kind = type(value)
    if kind is bool or kind is np.bool_:
        return "bool"
    if kind is int:
        return "int64"
    if kind is float:
        return "float64"
    return kind.__name__     # a NumPy scalar: 'float64', 'int64', 'int32', ...


def _to_key(obj: Any) -> Any:
    return tuple(obj) if isinstance(obj, list) else obj


class JITKernels(ModuleType):
    """numba's JIT kernels of the simulate path under one name: an attribute is the one of that
    name in ``_kernels``, else in ``_event_loop`` (:data:`JIT_MODULES`; each imported on first
    need). What :func:`kernels` gives without a fresh compiled module, and what the build
    exports from.

    Examples
    --------
    >>> J = jit_kernels()
    >>> J.run_chunk.__module__, J.SC_TOLF == J.module().SC_TOLF
    ('workbench.verify.simulation._event_loop', True)
    """

    def __init__(self) -> None:
        super().__init__(_JIT_MODULE + " (JIT)")

    @staticmethod
    def module() -> ModuleType:
        """The ``_kernels`` module (its constants, ``compile_seconds``)."""
        import importlib

        return importlib.import_module(_JIT_MODULE)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        import importlib

        for modname in JIT_MODULES:
            mod = importlib.import_module(modname)
            if name in vars(mod):
                value = vars(mod)[name]
                setattr(self, name, value)
                return value
        raise AttributeError(f"no kernel {name!r} in {', '.join(JIT_MODULES)}")


def jit_kernels() -> JITKernels:
    """The one :class:`JITKernels` of the process."""
    global _JIT
    if _JIT is None:
        _JIT = JITKernels()
    return _JIT


class AOTKernels(ModuleType):
    """The kernels of the compiled module, in the shape of :class:`JITKernels`: the constants of
    ``_kernels`` as attributes, each exported function as a callable that picks the compiled
    signature of its arguments' types. Anything else (a kernel that was not exported, a call with
    other argument types) comes from :func:`jit_kernels`, imported on first need."""

    def __init__(self, exts: dict[str, ModuleType], manifest: dict) -> None:
        super().__init__(_JIT_MODULE + " (compiled ahead of time)")
        self.__file__ = str(manifest.get("path", ""))
        self.digest = manifest["digest"]
        #: {kernel name: calls} that ran on the JIT because no exported signature matched
        self.fallbacks: dict[str, int] = {}
        for name, value in manifest["constants"].items():
            setattr(self, name, ast.literal_eval(value))
        for name, variants in manifest["exports"].items():
            table = {tuple(_to_key(k) for k in key): getattr(exts[mod], symbol)
                     for symbol, key, mod in variants}
            setattr(self, name, self._dispatcher(name, table))

    def _dispatcher(self, name: str, table: dict) -> Callable:
        jit, fallbacks = self._jit, self.fallbacks

        def call(*args):
            fn = table.get(tuple(map(arg_key, args)))
            if fn is None:
                fallbacks[name] = fallbacks.get(name, 0) + 1
                return getattr(jit(), name)(*args)
            return fn(*args)

        call.__name__ = call.__qualname__ = name
        call.__doc__ = f"{name} of the compiled module (the JIT's for other argument types)."
        return call

    @staticmethod
    def _jit() -> ModuleType:
        return jit_kernels()

    def compile_seconds(self) -> float:
        """Seconds spent compiling JIT kernels in this process (0 while numba is not loaded)."""
        mod = sys.modules.get(_JIT_MODULE)
        return float(mod.compile_seconds()) if mod is not None else 0.0

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        value = getattr(self._jit(), name)
        setattr(self, name, value)
        return value


def load_compiled() -> tuple[Any, str]:
    """(the AOTKernels, "") when a fresh module loads, else (None, why not)."""
    digest = source_digest()
    name = module_name(digest)
    suffixes = importlib.machinery.EXTENSION_SUFFIXES
    for d in search_dirs():
        manifest_path = d / f"{name}.json"
        if not manifest_path.is_file():
            continue
        try:
            manifest = json.loads(manifest_path.read_text())
            if manifest.get("digest") != digest:
                return None, f"{manifest_path} is stale"
            manifest["path"] = manifest_path
            exts = {}
            for mod in sorted({v[2] for variants in manifest["exports"].values() for v in variants}):
                so = next((d / f"{mod}{s}" for s in suffixes if (d / f"{mod}{s}").is_file()), None)
                if so is None:
                    return None, f"{d / mod} (named in {manifest_path.name}) is missing"
                spec = importlib.util.spec_from_file_location(mod, so)
                if spec is None or spec.loader is None:
                    return None, f"{so} cannot be loaded"
                ext = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(ext)
                exts[mod] = ext
            return AOTKernels(exts, manifest), ""
        except Exception as exc:  # noqa: BLE001 - any damage of a built file: the JIT instead
            text = str(exc).strip().splitlines()
            return None, f"the compiled module {name} failed to load ({type(exc).__name__}: {text[0] if text else ''})"
    older = [p for d in search_dirs() if d.is_dir() for p in d.glob("wbk_*.json")]
    if older:
        return None, "the compiled module was built from other sources (stale)"
    return None, _NOT_BUILT


def kernels() -> Any:
    """The simulator's kernels: the compiled module when it is present and fresh, else the JIT
    kernels (:func:`jit_kernels`; one warning line on stderr saying why). Loaded once per
    process.

    Examples
    --------
    >>> K = kernels()
    >>> K.EVENT_NAMES[0]
    'slip_to_stick'
    """
    global _KERNELS, _STATUS
    if _KERNELS is not None:
        return _KERNELS
    if not enabled():
        _STATUS = f"off ({ENV_SWITCH}=0)"
    else:
        found, why = load_compiled()
        if found is not None:
            _KERNELS, _STATUS = found, f"compiled ahead of time ({found.__file__})"
            return _KERNELS
        _STATUS = why
        from workbench.cache import notice

        if why != _NOT_BUILT or getattr(sys.stderr, "isatty", lambda: False)():
            # (never built: the JIT, as before any build; said on a terminal only)
            notice(f"{why}: the simulator uses numba's JIT kernels (to build the compiled module once: "
                   f"make kernels, or python -m workbench.verify.simulation.aot_build)", key="aot-kernels")
    _KERNELS = jit_kernels()
    return _KERNELS


@contextlib.contextmanager
def use(kernels_module: Any) -> Iterator[None]:
    """Within the block, the engine modules (:data:`ENGINE_MODULES`) call ``kernels_module``
    (e.g. :func:`jit_kernels`, or an :class:`AOTKernels`) instead of what
    :func:`kernels` gave them at import; restored on exit. For the build's warm-up and for
    comparing the two.

    Examples
    --------
    >>> with use(jit_kernels()):    # doctest: +SKIP
    ...     traj = simulate(loop, z0, 1.0)
    """
    import importlib

    saved = []
    for name in ENGINE_MODULES:
        mod = importlib.import_module(name)
        attr = "K" if hasattr(mod, "K") else "_K"
        saved.append((mod, attr, getattr(mod, attr)))
        setattr(mod, attr, kernels_module)
    try:
        yield
    finally:
        for mod, attr, value in saved:
            setattr(mod, attr, value)


def status() -> str:
    """Which kernels :func:`kernels` returned, and why (e.g. ``'the compiled module is not
    built'``)."""
    return _STATUS

"""The simulator's kernels compiled ahead of time: load them without importing numba.

The numba functions the engines call from Python come in three groups (:data:`GROUPS`), each a
namespace the engine modules hold under a name of their own (:data:`ALIASES`):

``kernels`` (``K = aot.kernels()``)
    :mod:`workbench.verify.simulation._kernels` and ``_event_loop``: the one event loop
    ``run_chunk`` of every p (its one-contact and p-contact specialisations), the one-contact
    field, forces, guards and the rest test.
``units`` (``KM = aot.kernels("units")``)
    :mod:`workbench.verify.simulation._units`: the p-contact unit encoding (initial modes, mode
    codes, the joint stick solve).
``sampled`` (``SK = aot.kernels("sampled")``)
    :mod:`workbench.verify.simulation._sampled_kernel`: the compiled sampled-data driver.

Importing numba and loading its cache of them costs about as much as a short simulation
itself, and the first run after an install compiles them (tens of seconds for the event loop).
:mod:`workbench.verify.simulation.aot_build` (run by ``make install`` / ``make demo``, or
``python -m workbench.verify.simulation.aot_build``) compiles those entry points once, with
``numba.pycc``, into CPython extension modules; :func:`kernels` returns them from those modules
when they are present and fresh, and the JIT functions themselves (:class:`JITKernels`)
otherwise.

What it holds
    A module ``wbk_<digest>_<symbol>`` (a ``.so``; one per export if the build had to split it) and
    its manifest ``wbk_<digest>.json``:
    the exported functions of each group, one symbol per argument-type signature the build's
    warm-up gave the JIT dispatcher (no signature is written by hand), and the module-level
    constants of each group's modules (``SC_*``, ``EVENT_NAMES``, ``UP_*``, ...), so that no
    constant is defined twice.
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
    exported signatures, and any kernel that was not exported (and any plain Python helper of a
    kernel module), run on the JIT module (that imports numba then); the results are the same,
    only the start-up is slower. The plain-NumPy helpers the engines call live outside the
    kernel modules for that reason (``_unit_pack.pack``, the writer of the p-contact array).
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

__all__ = ["ENV_DIR", "ENV_SWITCH", "GROUPS", "ALIASES", "JIT_MODULES", "engine_modules", "kernels", "jit_kernels",
           "JITKernels", "source_digest", "module_name", "search_dirs", "build_dir", "arg_key", "AOTKernels", "status",
           "use", "load_compiled"]

#: environment variable naming the folder of the compiled module
ENV_DIR = "WORKBENCH_AOT_DIR"
#: environment variable switching the compiled module off (``0``, ``false``, ``no``, ``off``)
ENV_SWITCH = "WORKBENCH_AOT"
_SIM = "workbench.verify.simulation."
#: the kernel groups: {group: the modules of its JIT kernels, in the order a name is looked up}
GROUPS = {"kernels": (_SIM + "_kernels", _SIM + "_event_loop"),
          "units": (_SIM + "_units",),
          "sampled": (_SIM + "_sampled_kernel",)}
#: the names an engine module gives each group (``K = aot.kernels()``, ``KM = aot.kernels("units")``,
#: ``SK = aot.kernels("sampled")``): the build exports every ``<alias>.<name>(...)`` call it finds
ALIASES = {"kernels": ("K", "_K"), "units": ("KM",), "sampled": ("SK",)}
#: the modules of the group ``kernels`` (:class:`JITKernels`)
JIT_MODULES = GROUPS["kernels"]
_DEFAULT = "kernels"

_HERE = pathlib.Path(__file__).resolve().parent
_JIT_MODULE = JIT_MODULES[0]
_JIT: dict[str, Any] = {}
_KERNELS: dict[str, Any] | None = None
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


#: {dtype: its name}, for arg_key (every call of a compiled kernel types its arguments)
_DTYPE_NAMES: dict[np.dtype, str] = {}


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
        dtype = value.dtype
        name = _DTYPE_NAMES.get(dtype)
        if name is None:         # dtype.name builds its string at every access: once per dtype
            name = _DTYPE_NAMES[dtype] = dtype.name
        return (name, value.ndim, layout, not flags.writeable)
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
    """numba's JIT kernels of one group (:data:`GROUPS`) under one name: an attribute is the one
    of that name in the group's first module (``_kernels`` for the group ``kernels``), else in
    the next (``_event_loop``); each module imported on first need. What :func:`kernels` gives
    without a fresh compiled module, and what the build exports from.

    Examples
    --------
    >>> J = jit_kernels()
    >>> J.run_chunk.__module__, J.SC_TOLF == J.module().SC_TOLF
    ('workbench.verify.simulation._event_loop', True)
    >>> J.group("units").group_name
    'units'
    """

    def __init__(self, group: str = _DEFAULT) -> None:
        super().__init__(GROUPS[group][0] + " (JIT)")
        self.group_name = group
        self.modules = GROUPS[group]

    def module(self) -> ModuleType:
        """The group's first module (for ``kernels``: ``_kernels``, its constants and
        ``compile_seconds``)."""
        import importlib

        return importlib.import_module(self.modules[0])

    def group(self, name: str) -> "JITKernels":
        """The JIT kernels of the group ``name``."""
        return jit_kernels(name)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        import importlib

        for modname in self.modules:
            mod = importlib.import_module(modname)
            if name in vars(mod):
                value = vars(mod)[name]
                setattr(self, name, value)
                return value
        raise AttributeError(f"no kernel {name!r} in {', '.join(self.modules)}")


def jit_kernels(group: str = _DEFAULT) -> JITKernels:
    """The one :class:`JITKernels` of the group ``group`` in the process."""
    if group not in _JIT:
        _JIT[group] = JITKernels(group)
    return _JIT[group]


def _group_table(manifest: dict, group: str) -> dict:
    """The manifest's ``{"exports": ..., "constants": ...}`` of ``group`` (the group ``kernels``
    at the top level, the others under ``"groups"``)."""
    if group == _DEFAULT:
        return manifest
    return manifest.get("groups", {}).get(group, {"exports": {}, "constants": {}})


class AOTKernels(ModuleType):
    """The kernels of one group (:data:`GROUPS`) of the compiled module, in the shape of
    :class:`JITKernels`: the constants of the group's modules as attributes, each exported
    function as a callable that picks the compiled signature of its arguments' types. Anything
    else (a kernel that was not exported, a call with other argument types) comes from
    :func:`jit_kernels`, imported on first need. ``fallbacks`` counts those calls, for every
    group (keys ``name`` in the group ``kernels``, ``group.name`` in the others)."""

    def __init__(self, exts: dict[str, ModuleType], manifest: dict, group: str = _DEFAULT,
                 siblings: dict[str, "AOTKernels"] | None = None,
                 fallbacks: dict[str, int] | None = None) -> None:
        super().__init__(GROUPS[group][0] + " (compiled ahead of time)")
        self.__file__ = str(manifest.get("path", ""))
        self.digest = manifest["digest"]
        self.group_name = group
        #: {kernel name: calls} that ran on the JIT because no exported signature matched
        self.fallbacks: dict[str, int] = {} if fallbacks is None else fallbacks
        self._siblings = {} if siblings is None else siblings
        self._siblings[group] = self
        table_ = _group_table(manifest, group)
        for name, value in table_.get("constants", {}).items():
            setattr(self, name, ast.literal_eval(value))
        for name, variants in table_.get("exports", {}).items():
            table = {tuple(_to_key(k) for k in key): getattr(exts[mod], symbol)
                     for symbol, key, mod in variants}
            setattr(self, name, self._dispatcher(name, table))
        if group == _DEFAULT:
            for other in GROUPS:
                if other != _DEFAULT:
                    AOTKernels(exts, manifest, other, self._siblings, self.fallbacks)

    def group(self, name: str) -> "AOTKernels":
        """The compiled kernels of the group ``name`` (from the same build)."""
        return self._siblings[name]

    def _dispatcher(self, name: str, table: dict) -> Callable:
        jit, fallbacks = self._jit, self.fallbacks
        key = name if self.group_name == _DEFAULT else f"{self.group_name}.{name}"

        def call(*args):
            fn = table.get(tuple(map(arg_key, args)))
            if fn is None:
                fallbacks[key] = fallbacks.get(key, 0) + 1
                return getattr(jit(), name)(*args)
            return fn(*args)

        call.__name__ = call.__qualname__ = name
        call.__doc__ = f"{name} of the compiled module (the JIT's for other argument types)."
        return call

    def _jit(self) -> ModuleType:
        return jit_kernels(self.group_name)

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


def _export_modules(manifest: dict) -> list[str]:
    names = set()
    for group in GROUPS:
        for variants in _group_table(manifest, group).get("exports", {}).values():
            names.update(v[2] for v in variants)
    return sorted(names)


def load_compiled() -> tuple[Any, str]:
    """(the AOTKernels of the group ``kernels``, "") when a fresh module loads, else (None, why
    not)."""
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
            for mod in _export_modules(manifest):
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


def kernels(group: str = _DEFAULT) -> Any:
    """The simulator's kernels of the group ``group`` (:data:`GROUPS`): the compiled module when
    it is present and fresh, else the JIT kernels (:func:`jit_kernels`; one warning line on
    stderr saying why). Loaded once per process, for every group at once.

    Examples
    --------
    >>> K = kernels()
    >>> K.EVENT_NAMES[0]
    'slip_to_stick'
    >>> kernels("units").group_name
    'units'
    """
    global _KERNELS, _STATUS
    if _KERNELS is not None:
        return _KERNELS[group]
    if group not in GROUPS:
        raise KeyError(f"no kernel group {group!r} (one of {', '.join(GROUPS)})")
    if not enabled():
        _STATUS = f"off ({ENV_SWITCH}=0)"
    else:
        found, why = load_compiled()
        if found is not None:
            _KERNELS, _STATUS = {g: found.group(g) for g in GROUPS}, f"compiled ahead of time ({found.__file__})"
            return _KERNELS[group]
        _STATUS = why
        from workbench.cache import notice

        if why != _NOT_BUILT or getattr(sys.stderr, "isatty", lambda: False)():
            # (never built: the JIT, as before any build; said on a terminal only)
            notice(f"{why}: the simulator uses numba's JIT kernels (to build the compiled module once: "
                   f"make kernels, or python -m workbench.verify.simulation.aot_build)", key="aot-kernels")
    _KERNELS = {g: jit_kernels(g) for g in GROUPS}
    return _KERNELS[group]


def engine_modules() -> list[str]:
    """The modules of the package that take kernels from :func:`kernels` (their source imports
    it from this module), found by reading the package's sources: the build exports their
    calls, :func:`use` swaps their kernels."""
    pkg = _HERE.parent.parent
    out = []
    for path in sorted(pkg.rglob("*.py")):
        if path.parent.name == "__pycache__" or path.resolve() == pathlib.Path(__file__).resolve():
            continue
        try:
            text = path.read_text()
        except OSError:
            continue
        if "simulation.aot import kernels" in text:
            rel = path.relative_to(pkg.parent).with_suffix("")
            out.append(".".join(rel.parts))
    return out


def _is_kernels(value: Any) -> bool:
    """A kernels namespace of a group (JIT, compiled, or the build's recorder)."""
    return isinstance(value, ModuleType) and isinstance(getattr(value, "group_name", None), str)


@contextlib.contextmanager
def use(kernels_module: Any) -> Iterator[None]:
    """Within the block, the engine modules (:func:`engine_modules`) call ``kernels_module``
    (e.g. :func:`jit_kernels`, or an :class:`AOTKernels`) and its sibling groups
    (``kernels_module.group(...)``) instead of what :func:`kernels` gave them at import;
    restored on exit. For the build's warm-up and for comparing the two.

    Examples
    --------
    >>> with use(jit_kernels()):    # doctest: +SKIP
    ...     traj = simulate(loop, z0, 1.0)
    """
    import importlib

    by_alias = {alias: group for group, aliases in ALIASES.items() for alias in aliases}
    saved = []
    for name in engine_modules():
        mod = importlib.import_module(name)
        for alias, group in by_alias.items():
            if _is_kernels(getattr(mod, alias, None)):
                saved.append((mod, alias, getattr(mod, alias)))
                setattr(mod, alias, kernels_module.group(group))
    try:
        yield
    finally:
        for mod, alias, value in reversed(saved):
            setattr(mod, alias, value)


def status() -> str:
    """Which kernels :func:`kernels` returned, and why (e.g. ``'the compiled module is not
    built'``)."""
    return _STATUS

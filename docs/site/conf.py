"""Sphinx configuration of the documentation site (``make docs``; staged by ``docs/site/build.py``).

The source directory is a staging folder under ``build/docs/src`` that ``build.py`` fills from the
repository (README, ``docs/*.md``, the notebooks, SPEC.md when it is reachable); this file is
read from ``docs/site`` with ``sphinx-build -c``. Everything is local: no intersphinx (CI has no
network to fetch inventories), so references to third-party objects are not checked (see
``nitpick_ignore_regex``), while every reference into ``workbench`` must resolve.
"""
from __future__ import annotations

import os
import re
from typing import Any

project = "workbench"
author = "workbench developers"
copyright = "workbench developers"

extensions = [
    "myst_nb",                    # Markdown (MyST) pages and executed notebooks
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",                   # NumPy-style docstrings
    "sphinx.ext.mathjax",
]

root_doc = "index"
templates_path = [os.path.join(os.path.dirname(os.path.abspath(__file__)), "_templates")]
# README.md and notebooks/README.md are included into index.md and notebooks.md, not pages of their own
exclude_patterns = ["README.md", "notebooks/README.md", "_build", "**/.ipynb_checkpoints"]
# .rst first: autosummary writes its stubs with the first suffix
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}

# ----------------------------------------------------------------------------- MyST and notebooks
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
# build.py marks notebooks that the test run already executed (same sources, no errors) with
# file-level ``mystnb.execution_mode = "off"``; every other notebook is executed here.
nb_execution_mode = "force"
nb_execution_raise_on_error = True     # a failing cell fails the build (CI)
nb_execution_timeout = 300             # per cell, as tests/notebooks
nb_execution_in_temp = True            # figures/ and gainsets/ the notebooks write stay out of the tree
nb_execution_show_tb = True
nb_merge_streams = True
# Markdown that a cell displays (``display(Markdown("$T(s) = …$"))``) is parsed as MyST, with the
# dollar maths of the pages, so its formulas are typeset too (CommonMark would leave them as text)
nb_render_markdown_format = "myst"

# ----------------------------------------------------------------------------- API reference
autosummary_generate = True
autosummary_imported_members = False
autodoc_member_order = "bysource"
# public members without a docstring are listed too (a docstring may refer to them, and the
# reference shows the whole public API, ``__all__`` where a module defines it)
autodoc_default_options = {"undoc-members": True}
autodoc_typehints = "signature"
autodoc_typehints_format = "short"
# NumPy's array aliases stay names in the signatures (autodoc would print the expanded
# ``_Buffer | _SupportsArray[dtype[Any]] | ...`` union of ``ArrayLike``)
autodoc_type_aliases = {"ArrayLike": "ArrayLike", "NDArray": "NDArray", "npt.ArrayLike": "ArrayLike",
                        "npt.NDArray": "NDArray"}
numpydoc_show_class_members = False    # autodoc lists members; numpydoc's tables would repeat them
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False       # "(n, n) ndarray" is prose, not a cross-reference
numpydoc_validation_checks: set[str] = set()

# ----------------------------------------------------------------------------- checks
nitpicky = True
_EXTERNAL = ("numpy", "np", "scipy", "sla", "sympy", "sp", "control", "cvxpy", "cp", "casadi", "ca", "numba",
             "pandas", "pd", "pyarrow", "pa", "dask", "distributed", "matplotlib", "mpl", "plt", "typer", "rich",
             "nbformat", "IPython", "pathlib", "os", "io", "typing", "collections", "types", "dataclasses",
             "datetime", "json", "enum", "concurrent", "tomllib", "importlib", "numpy.typing", "npt", "ast",
             "ctypes", "subprocess", "shutil", "tempfile", "signal", "csv", "math", "functools")
nitpick_ignore_regex = [
    (r"py:.*", rf"({'|'.join(re.escape(m) for m in _EXTERNAL)})(\..*)?"),
    (r"py:.*", r"(ndarray|array_like|ArrayLike|NDArray|Path|PathLike|Figure|Axes|StateSpace|TransferFunction)"),
    # private helpers (a leading underscore) are not part of the reference; docstrings and base
    # classes may still name them
    (r"py:.*", r"(.*\.)?_[A-Za-z]\w*(\..*)?"),
]
suppress_warnings: list[str] = []

# ----------------------------------------------------------------------------- HTML
html_theme = "alabaster"
html_title = "workbench"
html_theme_options = {"description": "friction compensation design", "page_width": "1180px",
                      "sidebar_width": "260px", "fixed_sidebar": True}
html_sidebars = {"**": ["about.html", "navigation.html", "relations.html", "searchbox.html"]}
html_show_sourcelink = False
# MathJax is served with the site (``_static/mathjax``, staged by build.py from the
# django-static-mathjax wheel of the docs extras), so the maths renders offline; the SVG output
# needs no web fonts (file:// pages cannot always load them). The staged ``_static`` folder is
# added to ``html_static_path`` once the source folder is known (``_static_from_source``).
mathjax_path = "mathjax/tex-svg-full.js"


# ----------------------------------------------------------------------------- short references
def _py_object(name: str) -> Any:
    """The Python object a dotted name denotes (a fresh object if it cannot be imported)."""
    import importlib

    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        try:
            for attr in parts[i:]:
                obj = getattr(obj, attr)
        except AttributeError:
            return object()
        return obj
    return object()


def _canonical(names: list[str]) -> str:
    """Of several names of one object, the one in its defining module (else the longest)."""
    obj = _py_object(names[0])
    home = f"{getattr(obj, '__module__', '')}.{getattr(obj, '__qualname__', '')}"
    return home if home in names else max(names, key=lambda n: n.count("."))


def _resolve_short_name(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """Resolve ``:class:`GainSet``` written in another module to the one documented object.

    Docstrings name workbench objects briefly (``:class:`GainSet``` in ``design.py`` means
    ``workbench.synthesis.gainset.GainSet``). Sphinx's default lookup only tries the current
    module; here a name that matches exactly one documented ``workbench`` object by its last
    components resolves to it (the defining module wins over a package re-export). A name that
    matches nothing stays a broken reference, and nitpicky mode reports it.
    """
    from sphinx.util.nodes import make_refnode

    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "").lstrip(".~")
    if not target:
        return None
    domain = env.get_domain("py")
    types = set(domain.objtypes_for_role(node.get("reftype", "obj")) or ())
    cands = [name for name, entry in domain.objects.items()
             if (name == target or name.endswith("." + target)) and not entry.aliased
             and (not types or entry.objtype in types)]
    if not cands:
        return None
    # a re-export (workbench.synthesis.GainSet) and the definition
    # (workbench.synthesis.gainset.GainSet) are one object: keep its canonical name
    # (functions, classes and methods by identity; data values only by name: equal numbers in
    # two modules are not one object)
    objects = [(name, _py_object(name)) for name in cands]   # kept alive: ids stay distinct
    groups: dict[Any, list[str]] = {}
    for name, obj in objects:
        groups.setdefault(id(obj) if hasattr(obj, "__qualname__") else name, []).append(name)
    cands = [_canonical(names) for names in groups.values()]
    here = str(node.get("py:module") or "")
    # a name the current module has (imported or re-exported, e.g. workbench.synthesize) means that object
    local = _py_object(f"{here}.{target}") if here else None
    if len(cands) > 1 and hasattr(local, "__qualname__"):
        mine = [c for c in cands if _py_object(c) is local]
        cands = mine or cands
    # the same name in several modules: the one nearest the current module (its own module,
    # then its package, then the package above ...)
    scopes = [".".join(here.split(".")[:i]) for i in range(here.count(".") + 1, 0, -1)] if here else []
    for scope in [None, *scopes]:
        near = cands if scope is None else [c for c in cands if c.startswith(scope + ".")]
        if len(near) == 1:
            break
    else:
        return None
    name = near[0]
    entry = domain.objects[name]
    return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, name)


# ----------------------------------------------------------------------------- docstrings
# The docstrings are written to be read in the source: |v| is an absolute value and a few module
# docstrings hold Markdown tables. reST would read |v| as a substitution and "| a | b |" as a line
# block, so before numpydoc parses a docstring, Markdown tables become list-tables and other bars
# are escaped (outside literals, roles, literal blocks and doctests).
_TABLE_SEP = re.compile(r"^\|?\s*:?-{3,}:?\s*(\|\s*:?-{3,}:?\s*)*\|?\s*$")
_SPANS = re.compile(r"(``.+?``|:[\w:.-]+:`[^`]*`|`[^`]*`_?)")


def _cells(line: str) -> list[str]:
    text = line.strip()
    text = text[1:] if text.startswith("|") else text
    text = text[:-1] if text.endswith("|") and not text.endswith("\\|") else text
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", text)]


def _escape_bars(text: str) -> str:
    parts = _SPANS.split(text)
    return "".join(p if i % 2 else p.replace("|", "\\|") for i, p in enumerate(parts))


_BORDER = re.compile(r"^\s*=+(\s+=+)+\s*$")


def _simple_table(block: list[str]) -> list[str]:
    """Escape bars in a reST simple table and re-pad its columns to keep them aligned."""
    border = block[0]
    starts = [m.start() for m in re.finditer(r"=+", border)]
    ends = [m.end() for m in re.finditer(r"=+", border)]
    rows: list[list[str] | None] = []
    for line in block:
        if _BORDER.match(line):
            rows.append(None)
            continue
        cells = [line[a:(starts[k + 1] if k + 1 < len(starts) else len(line))].rstrip()
                 for k, a in enumerate(starts)]
        rows.append([_escape_bars(c) for c in cells])
    widths = [max([e - a] + [len(r[k]) for r in rows if r is not None and k < len(starts) - 1])
              for k, (a, e) in enumerate(zip(starts, ends))]
    pad = " " * starts[0]
    out = []
    for r in rows:
        if r is None:
            out.append(pad + "  ".join("=" * w for w in widths))
        else:
            out.append((pad + "  ".join(c.ljust(w) for c, w in zip(r[:-1], widths)) + "  " + r[-1]).rstrip())
    return out


def _rst_friendly(lines: list[str]) -> list[str]:
    out: list[str] = []
    i, literal_indent = 0, None
    while i < len(lines):
        line = lines[i]
        stripped = line.lstrip()
        indent = len(line) - len(stripped)
        if literal_indent is not None:          # inside a literal block or directive body
            if stripped and indent <= literal_indent:
                literal_indent = None
            else:
                out.append(line)
                i += 1
                continue
        if stripped.startswith("|") and i + 1 < len(lines) and _TABLE_SEP.match(lines[i + 1].strip()):
            rows = [_cells(line)]
            j = i + 2
            while j < len(lines) and lines[j].lstrip().startswith("|"):
                rows.append(_cells(lines[j]))
                j += 1
            width = max(len(r) for r in rows)
            pad = " " * indent
            out += ["", f"{pad}.. list-table::", f"{pad}   :header-rows: 1", ""]
            for row in rows:
                row = row + [""] * (width - len(row))
                out.append(f"{pad}   * - {_escape_bars(row[0]) or ' '}")
                out += [f"{pad}     - {_escape_bars(c) or ' '}" for c in row[1:]]
            out.append("")
            i = j
            continue
        if _BORDER.match(line):  # a simple table: to its third border, or its second one if no header
            j, seen = i, 0
            while j < len(lines) and seen < 3:
                seen += bool(_BORDER.match(lines[j]))
                j += 1
                if seen == 2 and (j >= len(lines) or not lines[j].strip()):
                    break
            out += _simple_table(lines[i:j])
            i = j
            continue
        if stripped.startswith((">>>", "...")):   # doctest: leave the block alone
            while i < len(lines) and lines[i].strip():
                out.append(lines[i])
                i += 1
            continue
        out.append(_escape_bars(line))
        if stripped.endswith("::") or stripped.startswith(".. "):
            literal_indent = indent
        i += 1
    return out


def _process_docstring(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    lines[:] = _rst_friendly(lines)


def _process_signature(app: Any, what: str, name: str, obj: Any, options: Any, signature: str | None,
                       return_annotation: str | None) -> tuple[str | None, str | None] | None:
    """Signatures Sphinx would split at every comma: a dataclass field with ``default_factory``
    (shown as ``=<factory>``: show the factory call) and annotations autodoc left as quoted
    strings (``'dict[str, Any]'``: unquote them)."""
    import dataclasses

    if not signature:
        return None
    if "<factory>" in signature and dataclasses.is_dataclass(obj):
        for f in dataclasses.fields(obj):
            if f.default_factory is not dataclasses.MISSING and "<factory>" in signature:
                factory = getattr(f.default_factory, "__name__", "factory")
                signature = signature.replace("<factory>", f"{factory if factory.isidentifier() else 'factory'}()", 1)
    signature = re.sub(r"(:\s*)'([^'=]*)'", r"\1\2", signature)
    signature = _typer_defaults(obj, signature)
    if return_annotation:
        return_annotation = return_annotation.strip("'")
    return signature, return_annotation


_TYPER_DEFAULT = re.compile(r"(\w+)((?:\s*:\s*[^=,()]+)?)\s*=\s*<typer\.models\.\w+Info object>")


def _typer_defaults(obj: Any, signature: str) -> str:
    """A typer command's signature with each option's default value (``json_out: bool = False``)
    instead of the ``<typer.models.OptionInfo object>`` that declares it; a required argument
    (``typer.Argument(...)``) shows no default."""
    import inspect

    if "<typer.models." not in signature:
        return signature
    try:
        from typer.models import ParameterInfo
        params = inspect.signature(obj).parameters
    except (ImportError, TypeError, ValueError):
        return signature

    def one(match: re.Match[str]) -> str:
        name, annotation = match.group(1), match.group(2).rstrip()
        info = params[name].default if name in params else None
        if not isinstance(info, ParameterInfo) or info.default is ...:
            return name + annotation
        return f"{name}{annotation}={info.default!r}"

    return _TYPER_DEFAULT.sub(one, signature)


# ----------------------------------------------------------------------------- figures
_FIG_TITLE = re.compile(r"""(?:title|set_title|suptitle)\s*[=(]\s*f?(["'])(.+?)\1""")
_TEX_WORDS = {"in": "∈", "le": "≤", "leq": "≤", "ge": "≥", "geq": "≥", "lambda": "λ", "omega": "ω",
              "alpha": "α", "varepsilon": "ε", "epsilon": "ε", "tau": "τ", "dot": "", "hat": "", "mathrm": ""}


def _plain(text: str) -> str:
    """TeX of a heading as plain text for an alt text (``r \\in [0.98, 1.05]`` -> ``r ∈ [0.98, 1.05]``)."""
    text = re.sub(r"\\([A-Za-z]+)", lambda m: _TEX_WORDS.get(m.group(1), m.group(1)), text)
    return " ".join(re.sub(r"[{}$]|(?<=\w)_", "", text).split())


def _figure_captions(app: Any, doctree: Any, docname: str) -> None:
    """Every figure a notebook cell draws gets a caption and an alt text.

    myst-nb shows a cell's image output with its file hash as the alt text and no caption. Here
    the k-th figure of a page gets ``Figure k: <the titles the cell sets>`` (``title=``,
    ``set_title``, ``suptitle`` strings of the cell's source, f-string fields shown as ``…``), or
    ``Figure k: <section title>`` when the cell sets none, as its caption and alt text. Images of
    Markdown pages keep their own.
    """
    from docutils import nodes

    count = 0
    for img in list(doctree.findall(nodes.image)):
        cell = img.parent
        while cell is not None and cell.get("nb_element") != "cell_code":
            cell = cell.parent
        if cell is None:
            continue
        count += 1
        section = img.parent
        while section is not None and not isinstance(section, nodes.section):
            section = section.parent
        where = section[0].astext() if section is not None and len(section) else docname
        where = re.sub(r"^\s*\d+(\.\d+)*\.?\s+", "", where)
        source = next((n.astext() for c in cell.findall(nodes.container) if c.get("nb_element") == "cell_code_source"
                       for n in c.findall(nodes.literal_block)), "")
        titles = list(dict.fromkeys(re.sub(r"\{[^}]*\}", "…", m.group(2)) for m in _FIG_TITLE.finditer(source)))
        text = f"Figure {count}: " + _plain("; ".join(titles[:3]) if titles else where)
        img["alt"] = text
        if not isinstance(img.parent, nodes.figure):
            figure = nodes.figure("", classes=["nb-figure"], ids=[f"notebook-figure-{count}"])
            img.replace_self(figure)
            figure += img
            figure += nodes.caption("", text)


def _static_from_source(app: Any, config: Any) -> None:
    config.html_static_path = [*config.html_static_path, os.path.join(str(app.srcdir), "_static")]


def setup(app: Any) -> None:
    app.connect("config-inited", _static_from_source)
    app.connect("doctree-resolved", _figure_captions)
    app.connect("missing-reference", _resolve_short_name)
    # priority < 500: before numpydoc turns the NumPy sections into reST
    app.connect("autodoc-process-docstring", _process_docstring, priority=100)
    app.connect("autodoc-process-signature", _process_signature, priority=100)

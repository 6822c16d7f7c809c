"""The browser check of the documentation site (docs/site/check_site.py) in a real headless
Chromium, on small pages made here: it must see typeset maths, loaded images with alt texts, and
report each way a page can look broken to a reader (a formula left as TeX, an image that does
not load or has a file name for alt text). ``make docs`` runs the same check on the whole site.

Skipped where no Chromium or no docs tools are installed (CI installs both: Debian's ``chromium``
and ``make install-docs`` in ``.ci/run``).
"""
from __future__ import annotations

import importlib.util
import pathlib
import shutil

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
SITE = ROOT / "docs" / "site"


from tests.docs.site_modules import load as _load  # noqa: E402


check = _load("check_site")
build = _load("build")
BROWSER = check.find_browser()
_MATHJAX = importlib.util.find_spec("mathjax") is not None
needs_browser = pytest.mark.skipif(
    BROWSER is None or not _MATHJAX,
    reason="needs Chromium (apt-get install chromium) and the docs tools' MathJax (make install-docs)")

# a 1×1 PNG (8-bit RGBA), written as bytes so the test needs no image library
_PNG = bytes.fromhex("89504e470d0a1a0a0000000d4948445200000001000000010806000000"
                     "1f15c4890000000d49444154789c6360000002000001e221bc330000000049454e44ae426082")


def _page(folder: pathlib.Path, body: str) -> pathlib.Path:
    static = folder / "_static"
    build._stage_mathjax(static)
    (folder / "dot.png").write_bytes(_PNG)
    page = folder / "page.html"
    page.write_text(f"""<!DOCTYPE html><html><head><meta charset="utf-8">
<script defer src="_static/mathjax/tex-svg-full.js"></script></head>
<body>{body}</body></html>""", encoding="utf-8")
    return page


@needs_browser
def test_a_good_page_passes(tmp_path: pathlib.Path) -> None:
    page = _page(tmp_path, r"""<p>Inline <span class="math notranslate nohighlight">\(T(s) = H(sI - M)^{-1}B\)</span>.</p>
<div class="math notranslate nohighlight">\[\dot x = Ax + B\,u\]</div>
<p><code>$not maths$</code></p>
<img src="dot.png" alt="Figure 1: the phase portrait">""")
    result = check.probe(page, BROWSER)
    assert result["maths"] == 2 and result["images"] == 1
    assert check.problems(result) == []
    assert not list(tmp_path.glob(".wb-check-*")), "the probe's copy of the page is removed"


@needs_browser
def test_each_broken_thing_is_reported(tmp_path: pathlib.Path) -> None:
    page = _page(tmp_path, r"""<p>Left as text: $T(s) = H(sI - M)^{-1}B$ here.</p>
<div class="math notranslate nohighlight">\[\frac{1}{</div>
<img src="missing.png" alt="Figure 2: gone">
<img src="dot.png" alt="3f2a9c1b7d4e5f60a1b2c3d4e5f6a7b8">""")
    found = check.problems(check.probe(page, BROWSER))
    assert any(p.startswith("TeX shown as text") and "T(s)" in p for p in found), found
    assert any(p.startswith("image did not load") and "missing.png" in p for p in found), found
    assert any(p.startswith("image without a descriptive alt text") and "dot.png" in p for p in found), found
    # an unbalanced formula: MathJax typesets an error box (or leaves it untypeset); either is reported
    assert any(p.startswith(("MathJax error", "formula not typeset")) for p in found), found


def test_no_browser_means_a_note_not_a_failure(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(shutil, "which", lambda name: None)
    assert check.main([str(tmp_path)]) == 0


def test_notebook_figures_get_captions_and_alt_texts() -> None:
    """A cell's image output (as myst-nb lays it out: cell_code → source / output containers)
    becomes a numbered figure whose caption and alt text are the titles the cell sets, or the
    section title where it sets none; an image outside a cell is left alone."""
    from docutils import nodes
    from docutils.frontend import get_default_settings
    from docutils.parsers.rst import Parser
    from docutils.utils import new_document

    conf = _load("conf")
    doc = new_document("page", get_default_settings(Parser))

    def cell(source: str, uri: str) -> nodes.container:
        c = nodes.container(nb_element="cell_code")
        c += nodes.container("", nodes.literal_block(source, source), nb_element="cell_code_source")
        c += nodes.container("", nodes.image(uri=uri, alt="446c26be59ce465247b36fd28dcb2725"), nb_element="cell_code_output")
        return c

    section = nodes.section()
    section += nodes.title("", r"3. The loop at L = 40 < L_c: what exists?")
    section += cell('ax.set_title("L = 40: grey → rest, red → oscillating")\nfig.suptitle(f"run {k}")', "a.png")
    section += cell("plt.plot(t, x)", "b.png")
    section += nodes.image(uri="diagram.png", alt="the layers")
    doc += section
    conf._figure_captions(None, doc, "page")
    figures = list(doc.findall(nodes.figure))
    assert [f.next_node(nodes.caption).astext() for f in figures] == [
        "Figure 1: L = 40: grey → rest, red → oscillating; run …",
        "Figure 2: The loop at L = 40 < Lc: what exists?"]
    assert [f.next_node(nodes.image)["alt"] for f in figures] == [f.next_node(nodes.caption).astext() for f in figures]
    assert [i["alt"] for i in doc.findall(nodes.image) if i["uri"] == "diagram.png"] == ["the layers"]


def test_typer_defaults_replace_option_objects_in_signatures() -> None:
    conf = _load("conf")
    from workbench import cli

    sig = "(scenario: str = <typer.models.ArgumentInfo object>, json_out: bool = <typer.models.OptionInfo object>)"
    assert conf._typer_defaults(cli.describe, sig) == "(scenario: str, json_out: bool=False)"

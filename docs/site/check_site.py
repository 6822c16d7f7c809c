"""Open the built documentation site in a real browser and check what a reader sees.

``python docs/site/check_site.py build/docs/html`` (run by ``make docs`` after Sphinx). Every
page that has maths or images is opened in headless Chromium from the file system, as a reader
opening ``index.html`` offline would; after MathJax has typeset the page, a script reads:

- every formula (``.math`` element) holds a typeset MathJax container, and MathJax reported no
  error for it;
- no TeX is left as text outside code (``$…$``, ``\\(…\\)``: a formula the Markdown parser did
  not take as maths);
- every image has loaded (``naturalWidth > 0``) and has a non-empty alt text that is not a file
  name.

Exit status 0 if every page passes, 1 with one line per problem otherwise, 0 with a note when no
Chromium is installed (``apt-get install chromium``; CI installs it, so the check runs there).
The page is read through a copy with the checking script appended, written beside the page (so
relative links resolve) and removed afterwards.
"""
from __future__ import annotations

import argparse
import html
import json
import os
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "chrome")

_PROBE = """
<script>
window.addEventListener("load", function () {
  function report() {
    var imgs = Array.from(document.images);
    var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
                     .map(function (i) { return i.getAttribute("src"); });
    var noAlt = imgs.filter(function (i) {
      var a = (i.getAttribute("alt") || "").trim();
      return !a || /\\.(png|jpe?g|svg|gif)$/i.test(a) || /^[0-9a-f]{16,}$/i.test(a);
    }).map(function (i) { return i.getAttribute("src"); });
    var maths = Array.from(document.querySelectorAll(".math"));
    var untypeset = maths.filter(function (m) { return !m.querySelector("mjx-container"); })
                         .map(function (m) { return m.textContent.slice(0, 60); });
    var errors = Array.from(document.querySelectorAll("mjx-merror, [data-mjx-error]"))
                      .map(function (e) { return (e.getAttribute("data-mjx-error") || e.textContent).slice(0, 80); });
    var raw = [];
    var walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
    var re = /(\\$[^$\\s][^$]{0,200}?\\$)|(\\\\\\([^)]{0,200}\\\\\\))/;
    while (walker.nextNode()) {
      var n = walker.currentNode, p = n.parentElement;
      if (!p || p.closest("pre, code, script, style, mjx-container, .math, textarea")) continue;
      var m = re.exec(n.textContent);
      if (m) raw.push(m[0].slice(0, 60));
    }
    var out = document.createElement("pre");
    out.id = "wb-site-check";
    out.textContent = JSON.stringify({images: imgs.length, broken: broken, no_alt: noAlt, maths: maths.length,
                                      untypeset: untypeset, errors: errors, raw_tex: raw});
    document.body.appendChild(out);
  }
  if (window.MathJax && MathJax.startup && MathJax.startup.promise) {
    MathJax.startup.promise.then(report, report);
  } else {
    report();
  }
});
</script>
"""

_RESULT = re.compile(r'<pre id="wb-site-check">(.*?)</pre>', re.S)


def find_browser() -> str | None:
    """The path of a Chromium-family browser, or None."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def probe(page: pathlib.Path, browser: str, budget_ms: int = 30000) -> dict:
    """What the browser shows of ``page`` (see the module docstring): a dict of counts and lists."""
    copy = page.with_name(f".wb-check-{os.getpid()}-{page.name}")
    text = page.read_text(encoding="utf-8")
    text = text.replace("</body>", _PROBE + "</body>") if "</body>" in text else text + _PROBE
    copy.write_text(text, encoding="utf-8")
    try:
        with tempfile.TemporaryDirectory(prefix="wb-chromium-") as profile:
            run = subprocess.run(
                [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                 "--allow-file-access-from-files", f"--user-data-dir={profile}", "--no-first-run",
                 f"--virtual-time-budget={budget_ms}", "--dump-dom", copy.resolve().as_uri()],
                capture_output=True, text=True, timeout=budget_ms / 1000 + 60)
    finally:
        copy.unlink(missing_ok=True)
    found = _RESULT.search(run.stdout)
    if not found:
        return {"failed": f"the browser returned no result (exit {run.returncode})"}
    return json.loads(html.unescape(found.group(1)))


def problems(result: dict) -> list[str]:
    """One line per thing a reader would see wrong, from a :func:`probe` result."""
    if "failed" in result:
        return [result["failed"]]
    out = [f"image did not load: {src}" for src in result["broken"]]
    out += [f"image without a descriptive alt text: {src}" for src in result["no_alt"]]
    out += [f"formula not typeset: {t!r}" for t in result["untypeset"]]
    out += [f"MathJax error: {t!r}" for t in result["errors"]]
    out += [f"TeX shown as text: {t!r}" for t in result["raw_tex"]]
    return out


def pages_to_check(site: pathlib.Path) -> list[pathlib.Path]:
    """The pages with maths or images (the others have nothing for the browser to render)."""
    out = []
    for page in sorted(site.rglob("*.html")):
        if "_static" in page.parts or page.name.startswith(".wb-check-"):
            continue
        text = page.read_text(encoding="utf-8", errors="replace")
        if "<img" in text or 'class="math' in text or "$" in text:
            out.append(page)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("site", help="the built HTML folder (build/docs/html)")
    args = parser.parse_args(argv)
    site = pathlib.Path(args.site)
    browser = find_browser()
    if browser is None:
        print("docs: browser check skipped: no Chromium found (apt-get install chromium)", file=sys.stderr)
        return 0
    pages = pages_to_check(site)
    bad, maths, images = 0, 0, 0
    for page in pages:
        result = probe(page, browser)
        maths += result.get("maths", 0)
        images += result.get("images", 0)
        for line in problems(result):
            bad += 1
            print(f"docs: {page.relative_to(site)}: {line}", file=sys.stderr)
    print(f"docs: browser check ({pathlib.Path(browser).name}): {len(pages)} pages, {maths} formulas, "
          f"{images} images, {bad} problems", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Checks of the built HTML book (``_build/html``), as a reader would see it.

Two kinds of check:

* **Static** (needs only the build): each chapter named in :data:`FIGURE_REQUIREMENTS` has at
  least ``min_images`` ``<img>`` in its article body, and each MyST figure label
  (``:name: fig-2`` ...) is an element id in the page that holds an ``<img>``.
* **Browser**: the system's headless Chromium, driven by Playwright, opens every page of the
  table of contents from disk (``file://``) with the network unreachable: every request that is
  not for a local file (or a server on this machine) is aborted.  Every ``<img>`` must have
  loaded (``naturalWidth > 0``), with no JavaScript exception, no console error and no failed
  local request; the aborted remote requests are the only failures tolerated (the book needs
  none).  On every page with math, MathJax (served from the build) must have typeset all of it,
  without a MathJax error, and no raw TeX delimiter (``\\(``, ``\\[``, ``$$``) may be left in
  the visible text.  A full-page screenshot of each chapter is saved under
  ``_build/screenshots/`` for a person to look at.

``make test`` runs before ``make book``: without ``_build/html`` the build checks skip, unless
``FDI_REQUIRE_BOOK_BUILD=1`` (set it for the run after ``make book``), which makes a missing build
a failure.  Without Chromium or Playwright the browser checks skip, except under ``CI=true`` where
either missing is a failure (``.ci/install-chromium`` installs Chromium; Playwright is in the
``test`` extra and never downloads a browser).

While a chapter is still the placeholder ("Chapter in preparation"), its figure requirement is an
expected failure (xfail); once the real chapter lands it is enforced.
"""

from __future__ import annotations

import os
import shutil
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

import pytest
import yaml
from bs4 import BeautifulSoup

try:
    from playwright.sync_api import Error as PlaywrightError
    from playwright.sync_api import sync_playwright
except ImportError:  # the browser checks skip (fail under CI); the static ones still run
    PlaywrightError, sync_playwright = Exception, None

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "_build" / "html"
PLACEHOLDER_MARK = "Chapter in preparation"


@dataclass(frozen=True)
class FigureRequirement:
    """What one built chapter must show.

    page : path of the page under ``_build/html``.
    min_images : least number of ``<img>`` in the article body.
    figure_ids : MyST figure labels (``:name: fig-2``): element ids that must hold an ``<img>``.
    """

    page: str
    min_images: int
    figure_ids: tuple[str, ...] = ()


#: Tighten here when chapters gain figures.  Labels are global in a Sphinx project: a label may
#: appear in one page only.
FIGURE_REQUIREMENTS = (
    # Paper Figs. 2-5: signals for F1a and F1b, PCA scores for F1b, influence vectors for F1b.
    FigureRequirement("book/results.html", 3, ("fig-2", "fig-3", "fig-4")),
    FigureRequirement("book/influence_isolation.html", 1, ("fig-5",)),
)


def _truthy(name: str) -> bool:
    return os.environ.get(name, "").strip().lower() in {"1", "true", "yes", "on"}


def require_build() -> Path:
    if not (BUILD / "index.html").is_file():
        msg = f"no built book at {BUILD} (run `make book` first; `make test` runs before it)"
        if _truthy("FDI_REQUIRE_BOOK_BUILD"):
            pytest.fail(msg + " and FDI_REQUIRE_BOOK_BUILD is set")
        pytest.skip(msg)
    return BUILD


def _article(soup: BeautifulSoup):
    """The page's content, without the theme's navigation, header and footer."""
    return soup.find("article", class_="bd-article") or soup.find("main") or soup


def figure_problems(html: str, req: FigureRequirement) -> list[str]:
    """Everything by which ``html`` falls short of ``req`` (empty list: satisfied)."""
    soup = BeautifulSoup(html, "html.parser")
    body = _article(soup)
    problems = []
    n_img = len(body.find_all("img"))
    if n_img < req.min_images:
        problems.append(
            f"{req.page}: {n_img} <img> in the article, expected at least {req.min_images}"
        )
    for fid in req.figure_ids:
        el = soup.find(id=fid)
        if el is None:
            problems.append(f"{req.page}: no element with id={fid!r} (MyST `:name: {fid}`)")
        elif el.name != "img" and el.find("img") is None:
            problems.append(f"{req.page}: element id={fid!r} (<{el.name}>) holds no <img>")
    return problems


def _is_placeholder(html: str) -> bool:
    return PLACEHOLDER_MARK in _article(BeautifulSoup(html, "html.parser")).get_text()


# --------------------------------------------------------------------------------------------
# Static checks
# --------------------------------------------------------------------------------------------


def test_figure_check_itself():
    """The static checker accepts a page that meets a requirement and names each shortfall."""
    req = FigureRequirement("x.html", 2, ("fig-a", "fig-b"))
    good = (
        '<article class="bd-article"><figure id="fig-a"><img src="a.png"></figure>'
        '<div id="fig-b"><p><img src="b.png"></p></div></article>'
    )
    assert figure_problems(good, req) == []
    bad = (
        '<img src="logo.png"><article class="bd-article">'
        '<figure id="fig-a"><p>no image</p></figure><img src="c.png"></article>'
    )
    problems = figure_problems(bad, req)
    assert len(problems) == 3, problems
    assert "1 <img>" in problems[0]  # the logo outside the article does not count
    assert "fig-a" in problems[1] and "holds no <img>" in problems[1]
    assert "fig-b" in problems[2] and "no element" in problems[2]


def test_book_built_pages_exist():
    build = require_build()
    for page in ["index.html", "book/references.html", *{r.page for r in FIGURE_REQUIREMENTS}]:
        assert (build / page).is_file(), f"{page} missing from {build}"


@pytest.mark.parametrize("req", FIGURE_REQUIREMENTS, ids=lambda r: r.page)
def test_chapter_figures(req: FigureRequirement):
    build = require_build()
    page = build / req.page
    assert page.is_file(), f"{req.page} missing from {build}"
    html = page.read_text(encoding="utf-8")
    problems = figure_problems(html, req)
    if problems and _is_placeholder(html):
        pytest.xfail(f"{req.page} is still the placeholder chapter: " + "; ".join(problems))
    assert not problems, "\n".join(problems)


def unresolved_xrefs(html: str) -> list[str]:
    """Python cross-references ({py:func} ...) of a page that link nowhere.

    Sphinx renders a resolved reference as ``<a><code class="xref py ...">`` and an unresolved
    one (a renamed function, say) as the same ``<code>`` without the link, and silently: the
    build is not nit-picky.
    """
    soup = BeautifulSoup(html, "html.parser")
    return [
        code.get_text()
        for code in _article(soup).select("code.xref.py")
        if code.find_parent("a") is None
    ]


def test_xref_check_itself():
    page = (
        '<article class="bd-article"><a href="api/x.html#f"><code class="xref py py-func">'
        'f()</code></a><code class="xref py py-func">gone()</code></article>'
    )
    assert unresolved_xrefs(page) == ["gone()"]


def test_cross_references_resolve():
    """Every {py:func}/{py:class}/... of the chapters' prose links to the API reference."""
    build = require_build()
    bad, n_links = {}, 0
    for page in sorted(build.glob("book/*.html")):
        html = page.read_text(encoding="utf-8")
        n_links += html.count('class="xref py')
        if miss := unresolved_xrefs(html):
            bad[page.name] = miss
    assert not bad, f"Python cross-references that resolve nowhere: {bad}"
    assert n_links >= 50, f"only {n_links} Python cross-references in the chapters"


def test_bibliography_rendered():
    build = require_build()
    html = (build / "book" / "references.html").read_text(encoding="utf-8")
    text = BeautifulSoup(html, "html.parser").get_text(" ")
    for needle in (
        "Diagnosis of Parametric Faults Based on Identification and Statistical Methods",
        "Automatic Tuning of PID Controllers",  # paper ref [1]
        "Adapting Multivariate Analysis for Monitoring",
    ):  # paper ref [14]
        assert needle in text, f"{needle!r} not in the references page"
    # The paper's numbering: [1] is Astrom & Hagglund, [14] is Wise (the printed list).
    labels = {
        " ".join(d.get_text(" ").split()).split("]")[0].strip("[ "): d.get_text(" ")
        for d in BeautifulSoup(html, "html.parser").select("div.citation")
    }
    assert "Automatic Tuning of PID Controllers" in labels.get("1", ""), labels.keys()
    assert "Adapting Multivariate Analysis" in labels.get("14", ""), labels.keys()


# --------------------------------------------------------------------------------------------
# Headless Chromium through Playwright, with the network unreachable
# --------------------------------------------------------------------------------------------

#: Chromium's own flags.  Playwright drives the system's Chromium (``executable_path``): no
#: browser is ever downloaded (never run ``playwright install``).
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-dev-shm-usage",
    "--disable-extensions",
    "--mute-audio",
    # No name resolves: nothing can leave the machine even if a request slipped past the route.
    "--host-resolver-rules=MAP * ~NOTFOUND",
)

#: Where the screenshots of the chapters go, for a person to look at.
SCREENSHOTS = ROOT / "_build" / "screenshots"

#: Chapters whose equations must be on the page (and so typeset): a check that finds no math
#: anywhere would otherwise pass.
MATH_PAGES = (
    "book/arx.html",
    "book/rls.html",
    "book/pca_detection.html",
    "book/influence_isolation.html",
    "book/results.html",
)

_LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:")
_LOCAL_HOSTS = ("localhost", "127.0.0.1", "::1")


def is_local(url: str) -> bool:
    """True for a file of the build (or the page itself) or a server on this machine."""
    if not url or url.startswith(_LOCAL_SCHEMES):
        return True
    return urlsplit(url).hostname in _LOCAL_HOSTS


def toc_pages(toc: Path = ROOT / "_toc.yml") -> tuple[list[str], list[str]]:
    """HTML pages of the book from ``_toc.yml``: (chapters incl. the root, all pages)."""
    data = yaml.safe_load(toc.read_text(encoding="utf-8"))
    chapters = [data["root"]] + [c["file"] for c in data.get("chapters", [])]
    pages: list[str] = []

    def walk(entries):
        for e in entries:
            if "file" in e:
                pages.append(e["file"])
            walk(e.get("sections", []))

    pages.append(data["root"])
    walk(data.get("chapters", []))
    html = lambda files: [f + ".html" for f in files]  # noqa: E731
    return html(chapters), html(pages)


CHAPTER_PAGES, ALL_PAGES = toc_pages()


def chromium_path() -> str | None:
    for cand in ("/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")):
        if cand and os.access(cand, os.X_OK):
            return cand
    return None


def _browser_unavailable(msg: str) -> None:
    """Skip the browser check, or fail it under CI=true, where it is required."""
    if _truthy("CI"):
        pytest.fail(msg + " (CI=true: the browser check is required)")
    pytest.skip(msg)


def require_chromium() -> str:
    path = chromium_path()
    if path is None:
        _browser_unavailable(
            "Chromium not found (/usr/bin/chromium); install it with `bash .ci/install-chromium`"
        )
    return path


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium (the system's) for the module; every page gets a fresh context."""
    chromium = require_chromium()
    if sync_playwright is None:
        _browser_unavailable(
            "playwright is not installed (it is in the test extra: `make install`)"
        )
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium, args=list(CHROMIUM_ARGS))
        try:
            yield b
        finally:
            b.close()


# Run in the page after its load event: waits for every image (lazy ones made eager) and for
# MathJax's first typesetting, then reports the images, the math and any raw TeX left in the
# visible text (code blocks and MathJax's own output excluded).
_PROBE_JS = r"""
async () => {
  const imgs = Array.from(document.images);
  imgs.forEach(i => { if (i.loading === 'lazy') i.loading = 'eager'; });
  await Promise.all(imgs.map(i => i.complete ? null :
      new Promise(r => { i.addEventListener('load', r); i.addEventListener('error', r); })));
  let mathjax = 'absent';
  const mj = window.MathJax;
  if (mj && mj.startup && mj.startup.promise) {
    mathjax = await Promise.race([
      mj.startup.promise.then(() => 'typeset', () => 'failed'),
      new Promise(r => setTimeout(() => r('timeout'), 30000))]);
  }
  await new Promise(r => setTimeout(r, 300));
  const math = Array.from(document.querySelectorAll('.math'));
  const untypeset = math.filter(el => !el.querySelector('mjx-container'));
  const errors = Array.from(document.querySelectorAll('mjx-merror'))
      .map(e => e.getAttribute('data-mjx-error') || e.textContent);
  const skip = 'pre, code, script, style, textarea, noscript, mjx-container, .highlight';
  const raw = [];
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  const tex = /\\\(|\\\)|\\\[|\\\]|\$\$/;
  for (let n = walker.nextNode(); n; n = walker.nextNode()) {
    const el = n.parentElement;
    if (!el || el.closest(skip) || !el.checkVisibility()) continue;
    const m = n.data.match(tex);
    if (m) raw.push(n.data.slice(Math.max(0, m.index - 30), m.index + 40).trim());
  }
  return {title: document.title,
          images: imgs.map(i => ({src: i.currentSrc || i.src, naturalWidth: i.naturalWidth,
                                  complete: i.complete})),
          math: {mathjax: mathjax, elements: math.length,
                 containers: document.querySelectorAll('mjx-container').length,
                 untypeset: untypeset.slice(0, 5).map(e => e.textContent.slice(0, 60)),
                 n_untypeset: untypeset.length, errors: errors.slice(0, 5), raw: raw.slice(0, 5)}};
}
"""


@dataclass
class PageReport:
    url: str
    title: str = ""
    images: list[dict] = field(default_factory=list)
    math: dict = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)  # anything a reader would see broken
    blocked_remote: list[str] = field(default_factory=list)  # tolerated: remote, blocked on purpose


def load_in_chromium(
    browser, url: str, screenshot: Path | None = None, timeout: float = 60.0
) -> PageReport:
    """Open ``url`` with every remote request aborted; report images, math, errors, requests.

    Every request that is not for a local file (or a server on this machine) is aborted, as on
    a machine without a network.  Problems: an image that did not load, a JavaScript exception,
    a console error (other than the one Chromium logs for each aborted remote request), a failed
    local request, math that MathJax did not typeset or typeset with an error, raw TeX
    delimiters left in the visible text.  With ``screenshot``, the whole page is saved there.
    """
    report = PageReport(url)
    console, failed = [], []  # classified once the images are known
    context = browser.new_context(viewport={"width": 1280, "height": 900}, service_workers="block")
    context.set_default_timeout(timeout * 1000)

    def route(r):
        if is_local(r.request.url):
            r.continue_()
        else:
            report.blocked_remote.append(r.request.url)
            r.abort("internetdisconnected")

    try:
        context.route("**/*", route)
        page = context.new_page()
        page.on("pageerror", lambda exc: report.problems.append(f"JavaScript exception: {exc}"))
        page.on(
            "console",
            lambda msg: console.append((msg.type, msg.text, (msg.location or {}).get("url", ""))),
        )
        page.on("requestfailed", lambda req: failed.append((req.url, req.failure)))
        try:
            page.goto(url, wait_until="load")
        except PlaywrightError as exc:  # the page itself did not load
            report.problems.append(f"navigation failed: {exc}")
            return report
        value = page.evaluate(_PROBE_JS)
        report.title, report.images, report.math = value["title"], value["images"], value["math"]
        if screenshot is not None:
            screenshot.parent.mkdir(parents=True, exist_ok=True)
            page.screenshot(path=str(screenshot), full_page=True)
    finally:
        context.close()

    broken = {i["src"] for i in report.images if not i["naturalWidth"]}
    for u, failure in failed:
        if not is_local(u):
            if u not in report.blocked_remote:
                report.blocked_remote.append(u)
        elif u not in broken:
            report.problems.append(f"local request failed: {u} ({failure})")
    for kind, text, where in console:
        if kind not in ("error", "assert"):
            continue
        if where in broken or (where and not is_local(where)):
            continue  # a broken image or an aborted remote request, each reported on its own
        report.problems.append(f"console.{kind}: {text} ({where})")
    for img in report.images:
        if not img["naturalWidth"]:
            report.problems.append(f"image did not load: {img['src']}")
    m = report.math
    if m["n_untypeset"]:
        report.problems.append(
            f"{m['n_untypeset']} of {m['elements']} math elements not typeset "
            f"(MathJax: {m['mathjax']}), e.g. {m['untypeset']}"
        )
    if m["errors"]:
        report.problems.append(f"MathJax errors: {m['errors']}")
    if m["raw"]:
        report.problems.append(f"raw TeX delimiters in the visible text: {m['raw']}")
    return report


def _png(width: int, height: int) -> bytes:
    """A valid grey PNG, built with the standard library."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    raw = b"".join(b"\0" + b"\x80" * width for _ in range(height))
    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )


def test_is_local():
    for url in (
        "file:///x/index.html",
        "data:image/png;base64,AA",
        "about:blank",
        "http://localhost:8000/a.js",
        "http://127.0.0.1/",
        "http://[::1]:9/x",
    ):
        assert is_local(url), url
    for url in (
        "https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js",
        "http://localhost.example.com/",
        "https://user@evil.org/",
        "wss://x.org/s",
    ):
        assert not is_local(url), url


def test_toc_pages_lists_every_page_in_order():
    chapters, pages = toc_pages()
    assert chapters[0] == "book/intro.html" and pages[0] == "book/intro.html"
    assert set(chapters) <= set(pages) and len(pages) > len(chapters)
    assert pages.index("book/api.html") < pages.index("book/api/loop.html")
    assert pages.index("book/api/loop.html") < pages.index("book/api/loop/plant.html")
    assert "book/api/loop/plant.html" not in chapters


def test_browser_check_itself(browser, tmp_path):
    """The harness sees a loaded image, a broken one, a JS error, a blocked request, raw TeX."""
    (tmp_path / "ok.png").write_bytes(_png(7, 5))
    (tmp_path / "page.html").write_text(
        "<!doctype html><html><head><title>probe</title>"
        '<script src="https://cdn.invalid/remote.js"></script></head><body>'
        '<img src="ok.png" alt="ok"><img src="missing.png" alt="missing">'
        '<img src="ok.png" loading="lazy" style="margin-top:5000px" alt="lazy">'
        r'<p>Untypeset: <span class="math">\(\theta(k)\)</span></p><p>$$x^2$$</p>'
        "<pre>code may show \\(raw\\) TeX</pre>"
        "<script>throw new Error('probe-error')</script></body></html>",
        encoding="utf-8",
    )
    shot = tmp_path / "shots" / "page.png"
    rep = load_in_chromium(browser, (tmp_path / "page.html").as_uri(), screenshot=shot)
    assert rep.title == "probe"
    widths = {Path(i["src"]).name: i["naturalWidth"] for i in rep.images}
    assert len(rep.images) == 3 and widths["ok.png"] == 7 and widths["missing.png"] == 0, rep.images
    assert any("image did not load" in p and "missing.png" in p for p in rep.problems), rep.problems
    assert any("probe-error" in p for p in rep.problems), rep.problems
    assert rep.blocked_remote == ["https://cdn.invalid/remote.js"], rep
    assert not any("remote.js" in p for p in rep.problems), rep.problems
    assert any("1 of 1 math elements not typeset" in p for p in rep.problems), rep.problems
    raw = [p for p in rep.problems if p.startswith("raw TeX")]
    assert len(raw) == 1 and "theta" in raw[0] and "$$x^2$$" in raw[0] and "code may" not in raw[0]
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_browser_check_accepts_typeset_math(browser, tmp_path):
    """The same math typeset by the MathJax the book ships, offline: no problem reported."""
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        mathjax = distribution("sphinx-mathjax-offline").locate_file(
            "sphinx-mathjax-offline/static/mathjax/tex-chtml.js"
        )
    except PackageNotFoundError:
        pytest.skip("sphinx-mathjax-offline is not installed (book extra)")
    (tmp_path / "page.html").write_text(
        "<!doctype html><html><head><title>math</title>"
        f'<script defer src="{Path(mathjax).as_uri()}"></script></head><body>'
        r'<p>Inline <span class="math">\(\theta(k) = [a_1 \dots b_1]\)</span>.</p>'
        r'<div class="math">\[\Delta\gamma_i^* = '
        r"\frac{\Omega_i^T \Delta\theta}{\|\Omega_i\|^2}\]</div>"
        "</body></html>",
        encoding="utf-8",
    )
    rep = load_in_chromium(browser, (tmp_path / "page.html").as_uri())
    assert rep.math["mathjax"] == "typeset" and rep.math["containers"] == 2, rep.math
    assert not rep.problems and not rep.blocked_remote, rep


def _screenshot_path(page: str) -> Path | None:
    if page not in CHAPTER_PAGES:
        return None
    return SCREENSHOTS / (page.removesuffix(".html").replace("/", "_") + ".png")


@pytest.mark.parametrize("page", ALL_PAGES)
def test_built_page_in_browser(page, browser):
    build = require_build()
    path = build / page
    assert path.is_file(), f"{page} missing from {build}"
    rep = load_in_chromium(browser, path.resolve().as_uri(), screenshot=_screenshot_path(page))
    assert rep.title, f"{page}: no document title, the page did not render"
    assert not rep.problems, f"{page} in Chromium (network unreachable):\n" + "\n".join(
        rep.problems
    )
    assert all(i["naturalWidth"] > 0 for i in rep.images)
    if page in MATH_PAGES:
        assert rep.math["elements"] > 0, f"{page}: no math on the page"
    if rep.math["elements"]:
        assert rep.math["mathjax"] == "typeset", f"{page}: MathJax {rep.math['mathjax']}"
        assert rep.math["containers"] >= rep.math["elements"], rep.math

"""Checks of the PDF book (``make pdf`` -> ``_build/latex/fdi-repro.pdf``) with poppler's tools.

The PDF must be the whole book: a sane number of pages, every chapter's title, one embedded
image per figure of the chapters (every PNG output of the notebooks that the book shows),
equations typeset (a math font embedded), no unresolved reference (``??``) or citation
(``[?]``), no character that the fonts lack, and the bibliography with the paper's references.

``make test`` runs before ``make pdf``: without the PDF these checks skip, unless
``FDI_REQUIRE_BOOK_PDF=1`` (``.ci/run`` sets it after ``make pdf``), which makes a missing PDF a
failure.  Without poppler-utils they skip, except under ``CI=true`` (``.ci/install-tex``
installs it).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from functools import lru_cache
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PDF = ROOT / "_build" / "latex" / "fdi-repro.pdf"
#: Sane bounds on the page count (212 pages when the explorer chapter landed).
MIN_PAGES, MAX_PAGES = 120, 600
#: Cell tags that keep a cell's output out of the book.
HIDDEN = {"remove-cell", "remove_cell", "remove-output", "remove_output"}


def _truthy(name: str) -> bool:
    return os.environ.get(name, "").strip().lower() in {"1", "true", "yes", "on"}


def require_pdf() -> Path:
    if not PDF.is_file():
        msg = f"no PDF at {PDF} (run `make pdf` first; `make test` runs before it)"
        if _truthy("FDI_REQUIRE_BOOK_PDF"):
            pytest.fail(msg + " and FDI_REQUIRE_BOOK_PDF is set")
        pytest.skip(msg)
    return PDF


def poppler(tool: str, *args: str) -> str:
    """Output of a poppler-utils command on the PDF (skip, or fail under CI, without it)."""
    if shutil.which(tool) is None:
        msg = f"{tool} not found (poppler-utils; `bash .ci/install-tex` installs it)"
        if _truthy("CI"):
            pytest.fail(msg + " (CI=true: the PDF check is required)")
        pytest.skip(msg)
    return subprocess.run(
        [tool, *args], check=True, capture_output=True, text=True, timeout=300
    ).stdout


@lru_cache(maxsize=1)
def pdf_text() -> str:
    """The PDF's text in reading order, whitespace collapsed (hyphenation is rare here)."""
    return " ".join(poppler("pdftotext", str(require_pdf()), "-").split())


def chapters() -> list[tuple[str, str]]:
    """(source file, first-level title) of the root and every chapter of ``_toc.yml``."""
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text(encoding="utf-8"))
    out = []
    for f in [toc["root"]] + [c["file"] for c in toc["chapters"]]:
        nb, md = ROOT / f"{f}.ipynb", ROOT / f"{f}.md"
        if nb.is_file():
            cell = json.loads(nb.read_text(encoding="utf-8"))["cells"][0]
            text = "".join(cell["source"])
        else:
            text = md.read_text(encoding="utf-8")
        title = next(line[2:].strip() for line in text.splitlines() if line.startswith("# "))
        out.append((f, title))
    return out


def shown_figures() -> int:
    """PNG outputs of the chapters' notebooks that the book shows."""
    n = 0
    for f, _ in chapters():
        nb = ROOT / f"{f}.ipynb"
        if not nb.is_file():
            continue
        for cell in json.loads(nb.read_text(encoding="utf-8"))["cells"]:
            if cell["cell_type"] != "code" or HIDDEN & set(
                cell.get("metadata", {}).get("tags", [])
            ):
                continue
            n += sum("image/png" in o.get("data", {}) for o in cell.get("outputs", []))
    return n


def test_chapter_list_itself():
    titles = dict(chapters())
    assert titles["book/rls"] == "Recursive least squares with a variable forgetting factor"
    assert list(titles)[0] == "book/intro" and "book/references" in titles
    assert shown_figures() >= 10


def test_pdf_page_count():
    info = poppler("pdfinfo", str(require_pdf()))
    pages = int(re.search(r"^Pages:\s+(\d+)", info, re.M).group(1))
    assert MIN_PAGES <= pages <= MAX_PAGES, f"{pages} pages, expected {MIN_PAGES}-{MAX_PAGES}"


def _norm(text: str) -> str:
    return " ".join(text.split()).casefold()


def test_pdf_has_every_chapter():
    text = _norm(pdf_text())
    root, *rest = chapters()
    missing = [(f, t) for f, t in rest if _norm(t) not in text]
    assert not missing, f"chapter titles not in the PDF: {missing}"
    # The root page is the front matter: the book's title on the title page, then its text.
    config = yaml.safe_load((ROOT / "_config.yml").read_text(encoding="utf-8"))
    assert _norm(config["title"]) in text
    cell = json.loads((ROOT / f"{root[0]}.ipynb").read_text(encoding="utf-8"))["cells"][0]
    section = next(
        line[3:] for line in "".join(cell["source"]).splitlines() if line.startswith("## ")
    )
    assert _norm(section) in text, f"the root page's section {section!r} is not in the PDF"


def test_pdf_figures_present():
    listing = poppler("pdfimages", "-list", str(require_pdf())).splitlines()[2:]
    images = [row for row in listing if row.split()[2] == "image"]  # not the alpha masks
    want = shown_figures()
    assert len(images) >= want, f"{len(images)} images in the PDF, {want} figures in the chapters"


def test_pdf_equations_typeset():
    fonts = poppler("pdffonts", str(require_pdf()))
    assert re.search(r"Math", fonts), f"no math font embedded:\n{fonts}"
    # Numbered display equations of the chapters, e.g. (3.3), are referenced in the text.
    assert re.search(r"eq\. \(\d+\.\d+\)", pdf_text()), "no numbered equation reference"


def test_pdf_no_unresolved_references():
    text = pdf_text()
    for bad in ("??", "[?]"):
        at = text.find(bad)
        assert at < 0, f"unresolved {bad!r} in the PDF: ...{text[max(0, at - 80) : at + 40]}..."


def test_pdf_no_missing_characters():
    log = require_pdf().with_suffix(".log").read_text(encoding="utf-8", errors="replace")
    missing = sorted(set(re.findall(r"Missing character: There is no (.+?) \(U\+", log)))
    assert not missing, f"characters the fonts lack (dropped from the PDF): {missing}"


def test_pdf_bibliography():
    text = pdf_text()
    assert "Bibliography".casefold() in text.casefold()
    for needle in (
        "Diagnosis of Parametric Faults Based on Identification and Statistical Methods",
        "Automatic Tuning of PID Controllers",  # paper ref [1]
        "Adapting Multivariate Analysis for Monitoring",
    ):  # paper ref [14]
        assert needle in text, f"{needle!r} not in the PDF's bibliography"
    assert "Brito Palma et al." in text, "the author-year citations are not rendered"
    # The paper's numbering survives the LaTeX writer's single bibliography.
    assert re.search(r"\[1\] K\. J\. Astrom and T\. Hagglund\. Automatic Tuning", text)
    assert re.search(r"\[14\] B\. Wise\. Adapting Multivariate", text)

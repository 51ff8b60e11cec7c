"""book/references.bib: every entry formats in the book's styles; the paper's entry invents
nothing."""

from pathlib import Path

import pytest
from pybtex import database as pybtex_database
from pybtex.plugin import find_plugin

BIB = Path(__file__).resolve().parents[1] / "book" / "references.bib"


@pytest.fixture(scope="module")
def bib():
    return pybtex_database.parse_file(str(BIB))


@pytest.mark.parametrize("style", ["plain", "unsrt"])
def test_every_entry_formats_without_missing_fields(bib, style):
    # a missing required field (e.g. an @inproceedings without booktitle) raises here, and is a
    # warning -- an error under -W -- in the book build
    formatted = list(
        find_plugin("pybtex.style.formatting", style)().format_entries(bib.entries.values())
    )
    assert len(formatted) == len(bib.entries)


def test_the_papers_entry_states_only_what_the_paper_prints(bib):
    e = bib.entries["palma2005diagnosis"]
    assert e.type == "misc"
    assert "booktitle" not in e.fields and "journal" not in e.fields
    for value in e.fields.values():
        assert "[" not in value  # no placeholder text
    assert e.fields["year"] == "2005"
    assert "Manuscript received September 8, 2005" in " ".join(e.fields["note"].split())
    assert "no venue" in e.fields["note"]
    assert [str(p) for p in e.persons["author"]] == [
        "Brito Palma, L.",
        "Vieira Coito, F.",
        "Neves da Silva, R.",
    ]
    assert e.fields["keywords"] == "original"


def test_the_papers_reference_list_has_its_fourteen_entries(bib):
    paper = [k for k, e in bib.entries.items() if e.fields.get("keywords") == "paper"]
    assert len(paper) == 14
    assert paper[0] == "astrom1988automatic" and paper[-1] == "wise1991adapting"

"""Local Sphinx extension of the book: the PDF leaves out the API reference's module pages.

The API reference is one page per module of ``fdi_repro`` (written by ``_ext/api_pages.py``):
about 130 pages of docstrings in the PDF, which a reader of the printed book does not page
through.  In the LaTeX build, once the document tree has been assembled (every chapter inlined
into the root document, each in an ``addnodes.start_of_file`` node), the module pages -- the
documents under ``book/api/`` -- are removed.  The reference's own page, ``book/api.md``, stays,
with a note (an ``{only} latex`` block) that the module pages are in the HTML edition.  A
chapter's cross-reference to an API object then prints as its name (the code font of the role),
its internal link pointing nowhere; no numbered reference points into the API.  The HTML build is
untouched.
"""

from __future__ import annotations

from sphinx import addnodes
from sphinx.transforms.post_transforms import SphinxPostTransform

#: Documents left out of the PDF: the API reference's module pages.
PDF_EXCLUDED_PREFIX = "book/api/"


class DropApiPages(SphinxPostTransform):
    """Remove the included documents whose name starts with :data:`PDF_EXCLUDED_PREFIX`."""

    builders = ("latex",)
    default_priority = 5  # before the references are resolved and the sections rearranged

    def run(self, **kwargs) -> None:
        for node in list(self.document.findall(addnodes.start_of_file)):
            if str(node.get("docname", "")).startswith(PDF_EXCLUDED_PREFIX):
                node.parent.remove(node)


def setup(app):
    app.add_post_transform(DropApiPages)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}

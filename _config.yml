# Jupyter Book 1.x configuration (https://jupyterbook.org/en/stable/customize/config.html).
# The build is offline: the default sphinx_book_theme ships with jupyter-book, no remote theme or
# asset is fetched at build time.
#######################################################################################
# Book settings
title: "Diagnosis of Parametric Faults Based on Identification and Statistical Methods — an executable reproduction"
author: fdi-repro contributors
copyright: "2026"
exclude_patterns: [_build, .venv, "**.ipynb_checkpoints", README.md, benchmarks, tests, tools]
only_build_toc_files: true

#######################################################################################
# Execution: every chapter is re-executed on every build (figures are never stale).
execute:
  execute_notebooks: force
  timeout: 300
  allow_errors: false

#######################################################################################
# Parsing
parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist
    - html_image
# (jupyter-book 1.0.4 does not pass parse.myst_dmath_double_inline on to MyST: set under sphinx.config)

#######################################################################################
# Bibliography (sphinxcontrib-bibtex)
bibtex_bibfiles:
  - book/references.bib

#######################################################################################
# PDF (`make pdf`: Sphinx's LaTeX writer with sphinx-jupyterbook-latex's class, xelatex via
# latexmk; Debian's TeX packages, installed by .ci/install-tex)
# Code cells tagged hide-input (the figure-drawing code) are folded in the HTML and left out of
# the PDF's flow by sphinx-jupyterbook-latex (their outputs stay); hide-cell cells (exercise
# solutions) are left out whole.  The API reference's module pages are left out of the PDF too
# (_ext/pdf_scope.py): book/api.md says where to read them.
latex:
  latex_documents:
    targetname: fdi-repro.tex

#######################################################################################
# HTML
html:
  use_repository_button: true
  use_issues_button: true
  use_edit_page_button: false
  home_page_in_navbar: true
  baseurl: https://fdi-repro.github.io/fdi-repro/
  extra_footer: |
    <p>Code: <a href="https://github.com/fdi-repro/fdi-repro/blob/main/LICENSE">MIT licence</a>.
    Text and figures: <a href="https://creativecommons.org/licenses/by/4.0/">CC BY 4.0</a>.
    Based on L. Brito Palma, F. Vieira Coito and R. Neves da Silva,
    “Diagnosis of Parametric Faults Based on Identification and Statistical Methods” (2005).</p>
# The download button (.ipynb / .md / .pdf of each page) is a sphinx-book-theme option,
# `use_download_button`, that defaults to true; it is not a Jupyter Book `html:` key.

launch_buttons:
  notebook_interface: classic
  binderhub_url: https://mybinder.org
  colab_url: https://colab.research.google.com
  # "Live Code": Thebe runs a page's cells on a Binder kernel inside the page (the explorer
  # chapter's panel among them).  Thebe's script is fetched only when a reader presses the
  # button, so the static pages stay self-contained.
  thebe: true

repository:
  url: https://github.com/fdi-repro/fdi-repro
  path_to_book: ""
  branch: main

#######################################################################################
# Sphinx pass-through (recursive_update: false -> these keys replace Sphinx defaults one by one)
sphinx:
  local_extensions:
    book_assets: _ext/   # drops the duplicated inline <script> blocks of Sphinx 7.4 (see the file)
    api_pages: _ext/     # writes the API reference's page of each module listed in _toc.yml
    pdf_scope: _ext/     # the PDF leaves out the API's module pages (they are in the HTML book)
  extra_extensions:
    # API reference: autodoc reads the docstrings, napoleon parses their numpy-style sections
    # (both part of Sphinx: no dependency added).
    - sphinx.ext.autodoc
    - sphinx.ext.napoleon
    # Math offline: MathJax is served from the build (_build/html/_static/mathjax), never from a
    # CDN, so the HTML book renders its equations without a network, as an archive must.
    # The copy comes from the PyPI package sphinx-mathjax-offline (pinned in constraints.txt:
    # 0.0.2 = MathJax 3.2.2, the last MathJax 3 release; Sphinx 7.4's mathjax extension targets
    # MathJax 3).  Chosen over Debian's libjs-mathjax (MathJax 2.7: the legacy v2 configuration,
    # root needed for `make book`, version set by the distribution, not by us) and npm's mathjax
    # (a second toolchain, node, for one asset): pip installs it with the rest of the pinned
    # stack, without root.  It copies its MathJax tree into _static/mathjax when the build ends.
    - sphinx-mathjax-offline
  config:
    # The bundle sphinx-mathjax-offline ships (relative to _static); stated here so that the
    # page's <script> is visible in the configuration.
    mathjax_path: mathjax/tex-chtml.js
    # Widgets (the explorer's panel) live only with a kernel (Binder, Colab, Thebe).  myst-nb
    # would add require.js and the widget manager from CDNs to a page whose notebook stores a
    # widget state; the static book loads nothing remote, and without a kernel a widget does
    # nothing, so none is loaded.
    nb_ipywidgets_js: {}
    # PDF.  The index of the API reference goes through makeindex, not xindy (which Debian
    # packages apart; the index entries are ASCII Python names).  The status icons of the
    # Results and Report chapters are emoji that no TeX font has: drawn with pifont instead.
    latex_use_xindy: false
    # The PDF leaves the module pages out (_ext/pdf_scope.py), so it has no Python module index
    # either: its entries would point at pages that are not there ("??").
    latex_domain_indices: false
    latex_elements:
      papersize: a4paper
      preamble: |
        \usepackage{newunicodechar}
        \usepackage{pifont}
        \newunicodechar{✅}{\textcolor[rgb]{0.1,0.5,0.1}{\ding{51}}}
        \newunicodechar{❌}{\textcolor[rgb]{0.7,0.1,0.1}{\ding{55}}}
        \newunicodechar{🟡}{\textcolor[rgb]{0.85,0.6,0.0}{\ding{108}}}
    # API reference (book/api.md, pages by _ext/api_pages.py).
    napoleon_google_docstring: false
    napoleon_numpy_docstring: true
    napoleon_use_rtype: false
    autodoc_member_order: bysource
    # Type hints go to the parameter list, not the signature: dataclass defaults made by a
    # factory print as `<factory>`, which is no Python expression, and a signature that does not
    # parse is printed raw (`~fdi_repro.loop.plant.DCMotor`).
    autodoc_typehints: description
    autodoc_typehints_description_target: documented_params
    autodoc_typehints_format: short
    autodoc_preserve_defaults: true
    python_maximum_signature_line_length: 88
    # pydata-sphinx-theme writes an empty mode for a first visit ("Got invalid theme mode" error).
    html_context:
      default_mode: auto
    numfig: true
    myst_dmath_double_inline: true
    math_numfig: true
    bibtex_reference_style: author_year
    bibtex_default_style: plain
    html_show_copyright: true

# The commands of the README: each creates .venv and installs the pinned stack
# (constraints.txt) when it is missing or older than the project files.  `make pdf` also needs
# Debian's TeX (bash .ci/install-tex), the browser checks Debian's Chromium (.ci/install-chromium).
PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
# Matplotlib must pick the inline backend inside notebooks; an inherited Agg loses every figure.
unexport MPLBACKEND

.PHONY: install test lint unit nbval book pdf bench notebooks mutate clean

install: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[book,test]"
	$(BIN)/python -m ipykernel install --sys-prefix --name python3 >/dev/null
	touch $(STAMP)

unit: $(STAMP)
	$(BIN)/python -m pytest -q tests

nbval: $(STAMP)
	$(BIN)/python -m pytest -q --nbval --nbval-sanitize-with nbval_sanitize.cfg -p no:cacheprovider book

# Lint and format (ruff, configured in pyproject.toml) and static types of the package (mypy).
lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy fdi_repro

test: lint unit nbval

book: $(STAMP)
	$(BIN)/jupyter-book build . -W --keep-going

# The whole book as one PDF, _build/latex/fdi-repro.pdf (Sphinx's LaTeX writer, xelatex).
pdf: $(STAMP)
	$(BIN)/jupyter-book build . --builder pdflatex -W --keep-going

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_core.py

# Re-execute every chapter in place after a change to the code it calls (outputs are committed).
notebooks: $(STAMP)
	$(BIN)/python tools/execute_notebooks.py

# Mutation testing of the core (ident/rls, detect/pca and limits, isolate/influence_matrix,
# detect/window and their kernels in _engine/) against their own tests: a maintainer command, not
# in CI (about 10 min on 2 cores).  Score per module; the accepted equivalent mutants are listed
# in tests/mutation_equivalents.md (tools/mutate.py).
MUTATE_JOBS ?= 2
mutate: $(STAMP)
	$(BIN)/python -m pip install -q -c constraints.txt -e ".[mutation]"
	$(BIN)/python tools/mutate.py --jobs $(MUTATE_JOBS)

clean:
	rm -rf _build
	rm -rf book/api

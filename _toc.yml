# Table of contents (https://jupyterbook.org/en/stable/structure/toc.html)
format: jb-book
root: book/intro
options:  # chapter-prefixed numbers (Fig. 7.1, eq. 2.1): ours never clash with the paper's Fig. 2-5
  numbered: true
chapters:
  - file: book/verdict
  - file: book/arx
  - file: book/closed_loop
  - file: book/rls
  - file: book/pca_detection
  - file: book/influence_isolation
  - file: book/results
  - file: book/explorer
  - file: book/report
  - file: book/readings
  - file: book/beyond
  - file: book/works
  - file: book/heldout
  - file: book/api
    # One page per module, in the order of the data flow, grouped by stage: a stage's page is its
    # subpackage (its docstring), with the modules as sections.  Each book/api/<path> page is
    # generated from the docstrings of fdi_repro.<path> (slashes read as dots) by
    # _ext/api_pages.py: to add a module to the reference, add its line here.
    sections:
      - file: book/api/_validate
      - file: book/api/_engine
        sections:
          - file: book/api/_engine/jit
          - file: book/api/_engine/loop
          - file: book/api/_engine/rls
          - file: book/api/_engine/window
          - file: book/api/_engine/online
          - file: book/api/_engine/isolation
          - file: book/api/_engine/sequential
          - file: book/api/_engine/signatures
          - file: book/api/_engine/linsolve
          - file: book/api/_engine/selfnorm
          - file: book/api/_engine/switchfit
          - file: book/api/_engine/oefit
      - file: book/api/loop
        sections:
          - file: book/api/loop/plant
          - file: book/api/loop/controller
          - file: book/api/loop/discrete
          - file: book/api/loop/record
          - file: book/api/loop/simulation
          - file: book/api/loop/tuning
          - file: book/api/loop/linear
          - file: book/api/loop/conditions
          - file: book/api/loop/scenarios
          - file: book/api/loop/suites
      - file: book/api/ident
        sections:
          - file: book/api/ident/arx
          - file: book/api/ident/rls
          - file: book/api/ident/outputerror
          - file: book/api/ident/parity
      - file: book/api/detect
        sections:
          - file: book/api/detect/pca
          - file: book/api/detect/limits
          - file: book/api/detect/window
          - file: book/api/detect/sequential
      - file: book/api/isolate
        sections:
          - file: book/api/isolate/influence_matrix
          - file: book/api/isolate/influence
          - file: book/api/isolate/influencespec
          - file: book/api/isolate/signatures
          - file: book/api/isolate/mahalanobis
      - file: book/api/schemes
        sections:
          - file: book/api/schemes/base
          - file: book/api/schemes/paper
            sections:
              - file: book/api/schemes/paper/config
              - file: book/api/schemes/paper/nominal
              - file: book/api/schemes/paper/online
              - file: book/api/schemes/paper/models
              - file: book/api/schemes/paper/scheme
              - file: book/api/schemes/paper/diagnosis
          - file: book/api/schemes/settled
          - file: book/api/schemes/mahalanobis
          - file: book/api/schemes/signalpca
          - file: book/api/schemes/structured
          - file: book/api/schemes/structuredscheme
          - file: book/api/schemes/glr
            sections:
              - file: book/api/schemes/glr/config
              - file: book/api/schemes/glr/calibration
              - file: book/api/schemes/glr/model
              - file: book/api/schemes/glr/decision
              - file: book/api/schemes/glr/plant
              - file: book/api/schemes/glr/controller
              - file: book/api/schemes/glr/schedule
              - file: book/api/schemes/glr/scheme
          - file: book/api/schemes/variants
          - file: book/api/schemes/defaults
          - file: book/api/schemes/registry
      - file: book/api/studies
        sections:
          - file: book/api/studies/metrics
          - file: book/api/studies/pipeline
          - file: book/api/studies/evaluation
          - file: book/api/studies/experiments
          - file: book/api/studies/results
          - file: book/api/studies/montecarlo
          - file: book/api/studies/summary
          - file: book/api/studies/stored
          - file: book/api/studies/dither
          - file: book/api/studies/heldout
          - file: book/api/studies/readingaxes
          - file: book/api/studies/readings
          - file: book/api/studies/readingrunner
          - file: book/api/studies/readingsearch
          - file: book/api/studies/readingfiles
          - file: book/api/studies/information
          - file: book/api/studies/loopdelay
          - file: book/api/studies/outputs
          - file: book/api/studies/seeds
      - file: book/api/figures
        sections:
          - file: book/api/figures/base
          - file: book/api/figures/signals
          - file: book/api/figures/spaces
          - file: book/api/figures/loop
          - file: book/api/figures/distributions
          - file: book/api/figures/montecarlo
          - file: book/api/figures/readings
          - file: book/api/figures/schemes
      - file: book/api/explorer
      - file: book/api/cli
      - file: book/api/clichecks
      - file: book/api/clihelp
  - file: book/references

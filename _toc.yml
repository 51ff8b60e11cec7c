# Table of contents (https://jupyterbook.org/en/stable/structure/toc.html)
format: jb-book
root: book/intro
options:  # chapter-prefixed numbers (Fig. 7.1, eq. 2.1): ours never clash with the paper's Fig. 2-5
  numbered: true
chapters:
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
  - file: book/api
    # One page per module, in the order of the data flow.  Each book/api/<module> page is
    # generated from fdi_repro.<module>'s docstrings by _ext/api_pages.py: to add a module to the
    # reference, add its line here.
    sections:
      - file: book/api/kernels
      - file: book/api/plant
      - file: book/api/controller
      - file: book/api/simulation
      - file: book/api/scenarios
      - file: book/api/arx
      - file: book/api/rls
      - file: book/api/pca
      - file: book/api/detection
      - file: book/api/signalpca
      - file: book/api/isolation
      - file: book/api/influence
      - file: book/api/readings
      - file: book/api/readingrunner
      - file: book/api/readingsearch
      - file: book/api/readingsplots
      - file: book/api/diagnosis
      - file: book/api/experiments
      - file: book/api/results
      - file: book/api/metrics
      - file: book/api/variants
      - file: book/api/montecarlo
      - file: book/api/mcsummary
      - file: book/api/mcplots
      - file: book/api/outputs
      - file: book/api/schemes
      - file: book/api/outputerror
      - file: book/api/parity
      - file: book/api/sequential
      - file: book/api/signatures
      - file: book/api/structured
      - file: book/api/arming
      - file: book/api/mahalanobis
      - file: book/api/information
      - file: book/api/evaluation
      - file: book/api/schemefigures
      - file: book/api/figures
      - file: book/api/loopdelay
      - file: book/api/tuning
      - file: book/api/explorer
  - file: book/references

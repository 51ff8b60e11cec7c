"""Schemes, fifth stage of the data flow: complete diagnoses, detection and isolation together.

A *scheme* is an off-line ``fit_<scheme>(...)`` (or ``train_nominal``) that returns a frozen
model and an on-line ``run_<scheme>(record, model) -> SchemeResult``; the evaluation
(:mod:`fdi_repro.studies.evaluation`) judges every scheme by one function on the same records.

Modules:

* :mod:`~fdi_repro.schemes.base`: :class:`~fdi_repro.schemes.base.SchemeResult`, the interface
  every scheme offers to the evaluation;
* :mod:`fdi_repro.schemes.paper`: the paper's scheme (VFF-RLS -> sliding-window PCA ->
  influence matrix), its configuration, nominal model, on-line loop and diagnosis;
* :mod:`~fdi_repro.schemes.settled`: the paper's scheme armed when its estimator has settled;
* :mod:`~fdi_repro.schemes.mahalanobis`: the paper's detection with the Mahalanobis GLR
  isolation;
* :mod:`~fdi_repro.schemes.signalpca`: the "traditional" PCA on the loop signals the paper
  contrasts itself with (detection only);
* :mod:`~fdi_repro.schemes.structured`: a diagnosis that isolates on this benchmark
  (structured residuals, CUSUM, switched fault signatures);
* :mod:`~fdi_repro.schemes.variants`: the registry of the variants of the paper's scheme a Monte
  Carlo compares.
"""

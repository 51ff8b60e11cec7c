"""Schemes, fifth stage of the data flow: complete diagnoses, detection and isolation together.

A *scheme* is a configured object with ``fit(training, loop) -> model`` (off-line, frozen) and
``run(records, model) -> SchemeResult`` (on-line, batched over runs); every study reaches it by
name through the registry (:mod:`fdi_repro.schemes.registry`), and the evaluation
(:mod:`fdi_repro.studies.evaluation`) judges every scheme by one function on the same records.

Modules:

* :mod:`~fdi_repro.schemes.base`: the :class:`~fdi_repro.schemes.base.Scheme` protocol, its
  :class:`~fdi_repro.schemes.base.SchemeResult` and the :class:`~fdi_repro.schemes.base.Family`
  of schemes that share their work;
* :mod:`~fdi_repro.schemes.registry`: the registry (``register``, ``get``, ``names``) and the
  plug-ins;
* :mod:`~fdi_repro.schemes.variants`: the package's schemes as registry entries (the paper's
  scheme and its variants, signal PCA, the structured scheme and its ablations);
* :mod:`~fdi_repro.schemes.defaults`: the names of the schemes a Monte Carlo compares by
  default (no import of the schemes themselves);
* :mod:`fdi_repro.schemes.paper`: the paper's scheme (VFF-RLS -> sliding-window PCA ->
  influence matrix), its configuration, nominal model, on-line loop and diagnosis, and the
  family of its variants;
* :mod:`~fdi_repro.schemes.settled`: arming the paper's detector when its estimator has
  settled;
* :mod:`~fdi_repro.schemes.mahalanobis`: the Gaussian templates of the Mahalanobis GLR
  isolation of the paper's ``Delta theta(k)``;
* :mod:`~fdi_repro.schemes.signalpca`: the "traditional" PCA on the loop signals the paper
  contrasts itself with (detection only);
* :mod:`~fdi_repro.schemes.structured`: a diagnosis that isolates on this benchmark
  (structured residuals, CUSUM, switched fault signatures);
* :mod:`~fdi_repro.schemes.structuredscheme`: the structured scheme and its ablations as
  registry schemes;
* :mod:`fdi_repro.schemes.glr`: the GLR scheme (issue 18): self-normalised re-arming detection,
  isolation by continuous estimation of one physical parameter against a generic plant.
"""

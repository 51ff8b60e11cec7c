"""Isolation, fourth stage of the data flow: which parameter changed, and by how much?

Modules:

* :mod:`~fdi_repro.isolate.influence_matrix`: the influence-matrix method of paper II.E
  (eqs. (8)–(14)): angles to the fault templates, the eq. (12) magnitudes, the decision, and the
  code :data:`~fdi_repro.isolate.influence_matrix.UNKNOWN` of "a fault no template explains";
* :mod:`~fdi_repro.isolate.influence`: the influence vectors ``d theta / d gamma_j`` computed by
  simulating the loop;
* :mod:`~fdi_repro.isolate.influencespec`: the readings of "how the influence matrix is
  obtained", by name;
* :mod:`~fdi_repro.isolate.signatures`: fault signatures learned off-line by simulation (the
  switched output-error response of a fault) and their fit to a residual;
* :mod:`~fdi_repro.isolate.mahalanobis`: the Mahalanobis GLR isolation of ``Delta theta`` with
  the estimator's uncertainty.
"""

"""Detection, third stage of the data flow: is the identified model still the nominal one?

Modules:

* :mod:`~fdi_repro.detect.pca`: the static PCA of the ARX parameter vectors (paper II.D,
  eqs. (3)–(6)) and the SPE of a sample;
* :mod:`~fdi_repro.detect.limits`: the control limits of the PCA statistics (the T² limits of
  eq. (7) and their readings, the F-table lookup, the Q limit, the limits of the window mean);
* :mod:`~fdi_repro.detect.window`: the paper's sliding-window centroid test in the scores space
  and its alarm latch, on whole records and step by step;
* :mod:`~fdi_repro.detect.sequential`: sequential change detection on residuals
  (log-likelihood ratios, CUSUM, alarm episodes) for the structured scheme.
"""

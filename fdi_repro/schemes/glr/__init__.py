"""The GLR scheme: a self-normalised, re-arming diagnosis that isolates by continuous
estimation of one physical parameter at a time against a generic plant model (issue 18).

Registered as ``glr`` (:class:`~fdi_repro.schemes.glr.scheme.GLRScheme`).  Designed on the
issue-18 design suite, compared on its validation suite, judged on the held-out test suite
(``suites/issue18-*.toml``).  Modules, in the order of the data flow:

* :mod:`~fdi_repro.schemes.glr.config`: :class:`~fdi_repro.schemes.glr.config.GLRConfig`, every
  number of the design;
* :mod:`~fdi_repro.schemes.glr.calibration`: the approximate model calibrated to the identified
  nominal model, and the tables of each parameter's switched hypotheses;
* :mod:`~fdi_repro.schemes.glr.model`: :func:`~fdi_repro.schemes.glr.model.fit_glr`, the
  off-line part;
* :mod:`~fdi_repro.schemes.glr.decision`: the three tests of every decision and the label codes;
* :mod:`~fdi_repro.schemes.glr.plant`: the plant channel's hypotheses (switch and sliding
  windows, ramps, the generic plant);
* :mod:`~fdi_repro.schemes.glr.controller`: the controller channel's (``Kp``, ``Ti``);
* :mod:`~fdi_repro.schemes.glr.schedule`: detection and the decision schedule,
  :func:`~fdi_repro.schemes.glr.schedule.run_glr`;
* :mod:`~fdi_repro.schemes.glr.scheme`: the registry scheme.
"""

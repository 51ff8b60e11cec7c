"""Identification, second stage of the data flow: models fitted to the loop's records.

Modules:

* :mod:`~fdi_repro.ident.arx`: the ARX(na, nb, nk) model of paper eq. (1), its regressors,
  batch least squares, prediction and simulation;
* :mod:`~fdi_repro.ident.rls`: recursive least squares with the paper's variable forgetting
  factor (II.C, III.C), whole records and step by step;
* :mod:`~fdi_repro.ident.outputerror`: the output-error model of the plant side ``u -> y``
  (identification, simulation, residual);
* :mod:`~fdi_repro.ident.parity`: the controller-side parity residual (the identified PI law
  against the controller output).
"""

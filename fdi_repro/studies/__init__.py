"""Studies, sixth stage of the data flow: the schemes run on the paper's experiments and on many
runs, their numbers set beside the paper's, and the written results.

Modules:

* :mod:`~fdi_repro.studies.metrics`: the performance metrics of a scheme over many runs, with
  their intervals;
* :mod:`~fdi_repro.studies.pipeline`: the one composition of a study (simulate -> schemes ->
  per-run metrics) and the truth of a run;
* :mod:`~fdi_repro.studies.evaluation`: the target measures of a scheme from its
  :class:`~fdi_repro.schemes.base.SchemeResult`;
* :mod:`~fdi_repro.studies.experiments`: the paper's experiments (III.C, IV), the set-up they
  share, and per-run summaries;
* :mod:`~fdi_repro.studies.results`: the reproduction as data, our numbers beside the paper's;
* :mod:`~fdi_repro.studies.montecarlo`: the Monte Carlo evaluation (scenarios x schemes of the
  registry on the same records);
* :mod:`~fdi_repro.studies.summary`: the Monte Carlo's summaries, with their uncertainty, and
  its files;
* :mod:`~fdi_repro.studies.stored`: chosen per-run columns of a Monte Carlo written once and
  read back against their plan (the studies a chapter loads instead of simulating);
* :mod:`~fdi_repro.studies.dither`: the diagnosis against the dither level (the paper's "rich
  input signal");
* :mod:`~fdi_repro.studies.heldout`: the targets of a diagnosis judged on a held-out suite
  (issue 18): scenarios grouped by what they are, the worst of each group against its bound;
* :mod:`~fdi_repro.studies.readingaxes`, :mod:`~fdi_repro.studies.readings`,
  :mod:`~fdi_repro.studies.readingrunner`, :mod:`~fdi_repro.studies.readingsearch`,
  :mod:`~fdi_repro.studies.readingfiles`: which reading of the paper? the space of readings
  (its axes), a reading and its claims, the runner that scores one, the search over them and
  its files;
* :mod:`~fdi_repro.studies.information`: how much ``r`` and ``y`` alone say about ``R`` against
  ``Kp``;
* :mod:`~fdi_repro.studies.loopdelay`: the loop-delay question;
* :mod:`~fdi_repro.studies.outputs`: JSON-ready values and atomic files;
* :mod:`~fdi_repro.studies.seeds`: the seeds of the default runs.
"""

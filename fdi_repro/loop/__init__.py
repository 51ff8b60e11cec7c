"""The loop, first stage of the data flow: the plant, the PI controller and the hybrid
closed-loop simulation of paper Fig. 1 (II.B, III.A–C), with the relay tuning of the PI, the
linear closed loop and the fault scenarios.  It produces records (``r``, ``y``, ``u``, the true
fault); nothing here looks at a record.

Modules, in the order of the data flow:

* :mod:`~fdi_repro.loop.plant`: the DC motor of eq. (15), its exact zero-order-hold model, and
  the interface any other plant implements;
* :mod:`~fdi_repro.loop.controller`: the PI law with saturation and anti-windup, and the relay;
* :mod:`~fdi_repro.loop.discrete`: the discretised loop of a configuration (per-segment ZOH and
  PI coefficients, the operating point) and the checks that refuse one that cannot be simulated;
* :mod:`~fdi_repro.loop.record`: :class:`~fdi_repro.loop.record.SimRecord`, the signals of a
  batch of runs and their true fault signal;
* :mod:`~fdi_repro.loop.simulation`: :class:`~fdi_repro.loop.simulation.LoopConfig`, the faults
  and the batched hybrid simulation :func:`~fdi_repro.loop.simulation.simulate`;
* :mod:`~fdi_repro.loop.tuning`: relay-feedback auto-tuning with Ziegler–Nichols rules;
* :mod:`~fdi_repro.loop.linear`: the linear closed loop (state matrix and maps, spectral radius,
  exact ultimate gain);
* :mod:`~fdi_repro.loop.conditions`: the operating conditions of a scenario (noise, dither,
  reference, load, D/A, the model the schemes are fitted on);
* :mod:`~fdi_repro.loop.scenarios`: the scenarios of the evaluations (fault schedules and
  operating conditions, their spelling and their truth) and the seeds of their runs;
* :mod:`~fdi_repro.loop.suites`: suites of scenarios read from TOML files.
"""

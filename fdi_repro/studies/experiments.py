"""The paper's experiments (III.C, IV), its reported numbers, and per-run summaries.

Named experiments (all 1200 s, fault at 840 s, Ts = 1/3 s):

* ``nominal``: fault-free;
* ``F1a``: ``R -> 1.5 R``; ``F1b``: ``R -> 0.5 R`` (the paper's two);
* ``Kp+``: ``Kp -> 1.5 Kp``; ``Kp-``: ``Kp -> 0.5 Kp`` (faults of the second influence vector).

:data:`PAPER` holds every number the paper reports, as data, so that the comparison table of
the book and of ``fdi-repro reproduce`` is generated rather than typed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .._validate import check_positive
from ..isolate.influence import (
    InfluenceSpec,
    InfluenceStudy,
    influence_for,
    influence_spec,
    influence_study,
)
from ..isolate.influence_matrix import InfluenceMatrix
from ..loop.record import SimRecord
from ..loop.scenarios import FAULT_TIME, FaultProfile, Scenario
from ..loop.simulation import LoopConfig, simulate
from ..schemes.paper.config import DiagnosisConfig
from ..schemes.paper.diagnosis import DiagnosisResult, diagnose
from ..schemes.paper.nominal import NominalModel, train_nominal
from .metrics import run_metrics
from .seeds import DEFAULT_SEED

__all__ = [
    "FAULT_TIME",
    "EXPERIMENTS",
    "PAPER",
    "experiment_config",
    "RunSummary",
    "summarize",
    "summaries_from_metrics",
    "Setup",
    "setup",
    "nominal_model",
    "THETA_NOM",
    "run_experiments",
    "run_configs",
    "DEFAULT_SEED",
]

#: The named experiments: the paper's two faults and the faults of its second influence vector,
#: as :class:`fdi_repro.loop.scenarios.Scenario` (the same objects the Monte Carlo runs).
EXPERIMENTS = {
    "nominal": Scenario("nominal"),
    "F1a": Scenario("F1a", (FaultProfile("R", 1.5),)),
    "F1b": Scenario("F1b", (FaultProfile("R", 0.5),)),
    "Kp+": Scenario("Kp+", (FaultProfile("Kp", 1.5),)),
    "Kp-": Scenario("Kp-", (FaultProfile("Kp", 0.5),)),
}

#: Every number the paper reports (section, value, what it is).
PAPER: dict[str, Any] = {
    "eigenvalues": [3.36, 1.07, 0.43, 0.139, 4.06e-9],
    "explained_variance_2pc": 0.89,
    "n_components": 2,
    "F": 12.97,
    "gain": 1.2,
    "window": 15,
    "n_nominal_samples": 2400,
    "Kp": 1.69,
    "Ti": 6.42,
    "arx_order": (3, 2, 6),
    "F1a": {
        "detection_delay_s": 30.0,
        "isolation_after_detection_s": 1.0,
        "isolated_parameter": "R",
        "isolated_sign": +1,
        "fault_magnitude": 0.6,
        "true_magnitude": 0.5,
        "final_angle_deg": 0.0,
        "loop_stable": True,
    },
    "F1b": {
        "detection_delay_s": 2.0,
        "isolation_after_detection_s": 1.0,
        "isolated_parameter": "R",
        "isolated_sign": -1,
        "final_angle_deg": 180.0,
        "true_magnitude": -0.5,
        "loop_stable": False,
    },
}


def experiment_config(
    name: str, base: LoopConfig = LoopConfig(), fault_time: float = FAULT_TIME, ramp: float = 0.0
) -> LoopConfig:
    """Loop configuration of a named experiment (see :data:`EXPERIMENTS`).

    ``ramp`` [s] turns the abrupt fault ("R -> 1.5 R" at the fault time, the paper's) into a
    linear drift to the same final value over that many seconds
    (:class:`fdi_repro.loop.simulation.Fault`).
    """
    if name not in EXPERIMENTS:
        raise ValueError(f"name must be one of {tuple(EXPERIMENTS)}, got {name!r}")
    sc = EXPERIMENTS[name]
    if check_positive(ramp, "ramp", allow_zero=True) == 0.0 or sc.single is None:
        return sc.config(base, fault_time)
    return base.nominal().with_fault(sc.single.parameter, sc.single.factor, fault_time, ramp)


@dataclass(frozen=True)
class RunSummary:
    """Key numbers of one diagnosed run (the ones the paper reports, and a few more).

    Attributes
    ----------
    detection_delay_s : float or None
        First detection onset at or after the fault, minus the fault time [s].
    false_alarms_before_fault : int
        Detection onsets before the fault (whole run for a nominal run).
    isolated_parameter : str or None
        Parameter of the isolation signal at the end of the run.
    isolated_sign : int or None
    isolation_delay_s : float or None
        First sample, after the first post-fault detection, at which ``fi`` names the true
        parameter and sign, minus the fault time [s].
    isolation_after_detection_s : float or None
        The same, measured from the detection.
    fault_magnitude : float or None
        Mean eq. (12) magnitude of the true parameter's influence vector over the last
        ``tail`` seconds.
    final_angles_deg : dict
        Mean direct angle to each ``+Omega_j`` over the last ``tail`` seconds.
    detected_fraction_after : float
        Fraction of post-detection samples with ``fd`` True.
    correct_fraction : float or None
        Fraction of the detected post-fault samples at which ``fi`` names the true parameter
        and sign (None without a fault of an influence-matrix parameter, or if undetected).
    """

    detection_delay_s: float | None
    false_alarms_before_fault: int
    isolated_parameter: str | None
    isolated_sign: int | None
    isolation_delay_s: float | None
    isolation_after_detection_s: float | None
    fault_magnitude: float | None
    final_angles_deg: dict
    detected_fraction_after: float
    correct_fraction: float | None = None

    def to_dict(self) -> dict:
        return asdict(self)


def summaries_from_metrics(metrics: dict, names: Sequence[str]) -> list[RunSummary]:
    """One :class:`RunSummary` per run of a :func:`fdi_repro.studies.metrics.run_metrics` table
    (computed with ``fi``, ``fm_tail`` and ``an_tail``), in run order."""
    names = tuple(names)
    m = metrics

    def num(key, i):
        v = float(m[key][i])
        return None if not np.isfinite(v) else v

    out = []
    for i in range(len(m["detected"])):
        par = m["isolated_parameter"][i] or None
        sign = int(m["isolated_sign"][i])
        has_true = np.isfinite(float(m["magnitude"][i]))
        out.append(
            RunSummary(
                detection_delay_s=num("detection_delay_s", i),
                false_alarms_before_fault=int(m["false_alarms"][i]),
                isolated_parameter=par,
                isolated_sign=sign if par else None,
                isolation_delay_s=num("isolation_delay_s", i),
                isolation_after_detection_s=num("isolation_after_detection_s", i),
                fault_magnitude=num("magnitude", i) if has_true else None,
                final_angles_deg={nm: float(m[f"angle_{nm}"][i]) for nm in names},
                detected_fraction_after=float(m["detected_fraction_after"][i]),
                correct_fraction=num("correct_fraction", i),
            )
        )
    return out


def summarize(result: DiagnosisResult, run: int = 0, tail: float = 30.0) -> RunSummary:
    """Summarise run ``run`` of a diagnosis result (see :class:`RunSummary`).

    The numbers are those of :func:`fdi_repro.studies.metrics.run_metrics`, the definitions the
    Monte Carlo uses too (:func:`summaries_from_metrics`).
    """
    rec = result.record
    cfg = rec.configs[run]
    Ts = rec.Ts
    K = rec.y.shape[1]
    names = result.imx.names
    ntail = max(1, int(round(tail / Ts)))
    if cfg.faults:
        fault = min(cfg.faults, key=cfg.fault_step)
        kf = min(cfg.fault_step(fault), K)
        true = (names.index(fault.parameter) + 1) * fault.sign if fault.parameter in names else 0
        delta = fault.factor - 1.0
    else:
        kf, true, delta = K, 0, 0.0
    sl = slice(run, run + 1)
    m = run_metrics(
        result.onset[sl],
        result.fd[sl],
        kf,
        result.config.arm_step(Ts),
        Ts,
        names,
        true,
        delta,
        fi=result.fi[sl],
        fm_tail=result.fm[sl, -ntail:],
        an_tail=result.an[sl, -ntail:],
    )
    return summaries_from_metrics(m, names)[0]


#: Readings of "the nominal ARX parameters, theta_nom, have been estimated in the nominal region"
#: (III.C): the mean of the nominal RLS estimates (the PCA mean) or the batch least-squares fit
#: of the influence study's long nominal records.
THETA_NOM = ("rls-mean", "batch-ls")


@dataclass(frozen=True, eq=False)
class Setup:
    """The off-line part of the scheme: nominal model and influence matrices.

    Attributes
    ----------
    loop : LoopConfig
    diagnosis : DiagnosisConfig
    nominal : NominalModel
    influence : InfluenceStudy
        Central and secant matrices by simulation (also for another ``influence_spec``).
    imx : InfluenceMatrix
        The influence matrix used on-line (central differences unless chosen otherwise), with
        ``theta_nom = nominal.theta_nom``.
    influence_spec : InfluenceSpec
        How ``imx`` was obtained.
    theta_nom : {"rls-mean", "batch-ls"}
        Which ``theta_nom`` the isolation uses (:data:`THETA_NOM`).
    """

    loop: LoopConfig
    diagnosis: DiagnosisConfig
    nominal: NominalModel
    influence: InfluenceStudy
    imx: InfluenceMatrix
    influence_spec: InfluenceSpec = InfluenceSpec()
    theta_nom: str = "rls-mean"


def nominal_model(
    loop: LoopConfig = LoopConfig(),
    diagnosis: DiagnosisConfig = DiagnosisConfig(),
    nominal_record=None,
    theta_nom: str = "rls-mean",
    study: InfluenceStudy | None = None,
) -> NominalModel:
    """The nominal PCA model of :func:`setup` (trained on a fault-free run of ``loop``).

    Parameters
    ----------
    loop : LoopConfig
        Nominal loop (its faults are ignored).
    diagnosis : DiagnosisConfig
    nominal_record : SimRecord, optional
        Training record; default a fault-free run with ``diagnosis.training_seed``.
    theta_nom : {"rls-mean", "batch-ls"}
        See :data:`THETA_NOM`; ``"batch-ls"`` takes ``study.theta_nom`` (the detection keeps
        the PCA mean: only the isolation's ``Delta theta`` changes).
    study : InfluenceStudy, optional
        Required for ``theta_nom="batch-ls"``.
    """
    if theta_nom not in THETA_NOM:
        raise ValueError(f"theta_nom must be one of {THETA_NOM}, got {theta_nom!r}")
    if nominal_record is None:
        nominal_record = simulate(loop.nominal(), [diagnosis.training_seed])
    nominal = train_nominal(nominal_record, diagnosis)
    if theta_nom == "batch-ls":
        if study is None or study.theta_nom.shape != nominal.theta_nom.shape:
            raise ValueError("theta_nom='batch-ls' needs the influence study of the same order")
        nominal = NominalModel(
            pca=nominal.pca,
            theta_nom=np.array(study.theta_nom, copy=True),
            limit=nominal.limit,
            samples=nominal.samples,
            Ts=nominal.Ts,
        )
    return nominal


def setup(
    loop: LoopConfig = LoopConfig(),
    diagnosis: DiagnosisConfig = DiagnosisConfig(),
    parameters=("R", "Kp"),
    influence: str | InfluenceSpec = "central",
    nominal_record=None,
    theta_nom: str = "rls-mean",
) -> Setup:
    """Build the nominal PCA model (from a fault-free training run) and the influence matrices.

    Parameters
    ----------
    loop : LoopConfig
        Nominal loop.
    diagnosis : DiagnosisConfig
    parameters : sequence of str
        Influence vectors to compute (paper: R and Kp), each fitted with ``diagnosis.order``.
    influence : InfluenceSpec or str
        How the on-line influence matrix is obtained: an
        :class:`~fdi_repro.isolate.influencespec.InfluenceSpec` or a name of
        :data:`fdi_repro.isolate.influencespec.INFLUENCE_READINGS` (``"central"``, ``"secant-1.5"``,
        ``"secant-0.5"``, ``"asymptotic"``...); not one that depends on the fault
        (``factor="fault"``), which has no single matrix.
    nominal_record : SimRecord, optional
        Training record; default a fault-free run with ``diagnosis.training_seed``.
    theta_nom : {"rls-mean", "batch-ls"}
        See :data:`THETA_NOM`.

    Raises
    ------
    ValueError
        If an argument has the wrong type or value (checked before any simulation), or
        ``nominal_record`` is sampled at another period than ``loop``.
    """
    if not isinstance(loop, LoopConfig):
        raise ValueError(f"loop must be a LoopConfig, got {type(loop).__name__}")
    if not isinstance(diagnosis, DiagnosisConfig):
        raise ValueError(f"diagnosis must be a DiagnosisConfig, got {type(diagnosis).__name__}")
    if theta_nom not in THETA_NOM:
        raise ValueError(f"theta_nom must be one of {THETA_NOM}, got {theta_nom!r}")
    if nominal_record is not None:
        if not isinstance(nominal_record, SimRecord):
            raise ValueError(
                f"nominal_record must be a SimRecord or None, got {type(nominal_record).__name__}"
            )
        if not math.isclose(nominal_record.Ts, loop.Ts, rel_tol=1e-9):
            raise ValueError(
                f"nominal_record is sampled at Ts = {nominal_record.Ts:g} s, the loop at "
                f"Ts = {loop.Ts:g} s: the nominal model must be trained at the loop's period"
            )
    spec = influence_spec(influence)
    if spec.depends_on_fault:
        raise ValueError(
            f"influence {spec.label!r} depends on the fault's size: give the "
            "factor (e.g. 'secant-1.5') or use fdi_repro.studies.readings"
        )
    nom_loop = loop.nominal()
    # the influence vectors must live in the parameter space of the on-line model
    study = influence_study(nom_loop, parameters, order=diagnosis.order)
    nominal = nominal_model(nom_loop, diagnosis, nominal_record, theta_nom, study)
    imx = influence_for(
        spec, nom_loop, parameters, diagnosis.order, study, diagnosis.forgetting, diagnosis.p0
    )
    imx = InfluenceMatrix(imx.Omega, imx.names, nominal.theta_nom)
    return Setup(
        loop=loop,
        diagnosis=diagnosis,
        nominal=nominal,
        influence=study,
        imx=imx,
        influence_spec=spec,
        theta_nom=theta_nom,
    )


def run_experiments(names, seeds, s: Setup, ramp: float = 0.0) -> DiagnosisResult:
    """Simulate and diagnose named experiments, batched: one run per (name, seed) pair.

    ``names`` and ``seeds`` are zipped (give equal lengths, or one name for many seeds).
    With ``s.diagnosis.training == "same-run"`` the nominal model is re-fitted on the pooled
    nominal regions of these runs.  ``ramp`` [s]: the faults as linear drifts
    (:func:`experiment_config`).
    """
    names = [names] if isinstance(names, str) else list(names)
    seeds = [seeds] if isinstance(seeds, (int, np.integer)) else list(seeds)
    if len(names) == 1:
        names = names * len(seeds)
    if len(names) != len(seeds):
        raise ValueError(f"names and seeds have mismatched lengths {len(names)} and {len(seeds)}")
    return run_configs([experiment_config(n, s.loop, ramp=ramp) for n in names], seeds, s)


def run_configs(configs: Sequence[LoopConfig], seeds: Sequence[int], s: Setup) -> DiagnosisResult:
    """Simulate and diagnose loop configurations, batched: one run per (config, seed) pair.

    The on-line part of the scheme for any fault schedule (:func:`run_experiments` is this for
    the named experiments).  ``configs`` are :class:`~fdi_repro.loop.simulation.LoopConfig`,
    normally ``s.loop`` with a fault schedule (the off-line model in ``s`` describes ``s.loop``
    without faults), and ``seeds`` their noise seeds, of equal lengths.  With
    ``s.diagnosis.training == "same-run"`` the nominal model is re-fitted on the pooled nominal
    regions of these runs.
    """
    configs, seeds = list(configs), list(seeds)
    if len(configs) != len(seeds):
        raise ValueError(
            f"configs and seeds have mismatched lengths {len(configs)} and {len(seeds)}"
        )
    rec = simulate(configs, seeds)
    nominal = s.nominal
    if s.diagnosis.training == "same-run":
        nominal = nominal_model(s.loop, s.diagnosis, rec, s.theta_nom, s.influence)
    imx = InfluenceMatrix(s.imx.Omega, s.imx.names, nominal.theta_nom)
    return diagnose(rec, nominal, imx, s.diagnosis)

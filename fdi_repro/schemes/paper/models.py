"""The off-line models of the paper's family of schemes (:mod:`~fdi_repro.schemes.paper.scheme`).

:class:`PaperBase` is what every member shares: the diagnosis configuration, the nominal model
of the VFF-RLS estimates (:func:`~fdi_repro.schemes.paper.nominal.train_nominal`), the influence
matrices by kind (central derivative and the x1.5 secant of
:func:`fdi_repro.isolate.influence.influence_study`, with ``theta_nom``) and the training record.
:func:`paper_base` fits it from a training record and the nominal loop; a caller that already
holds these parts (the Monte Carlo's set-up) builds it with :meth:`PaperBase.create`.

:class:`PaperModel` is one member's model: the estimator it runs (configuration and nominal
model; a constant-forgetting member has its own), its T² and Q limits, its influence matrix and,
for the Mahalanobis isolation, its Gaussian templates.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from ...detect.limits import q_limit_window
from ...isolate.influence import influence_for, influence_spec, influence_study
from ...isolate.influence_matrix import InfluenceMatrix
from ...isolate.mahalanobis import GaussianTemplates
from ...loop.simulation import LoopConfig, SimRecord
from .config import DiagnosisConfig, ThresholdMode
from .nominal import NominalModel, threshold, train_nominal

__all__ = ["PaperBase", "PaperModel", "Estimator", "paper_base", "INFLUENCE_KINDS"]

#: Influence matrices a member of the family may isolate with.
INFLUENCE_KINDS = ("central", "secant")
#: The influence vectors of the paper (III.C).
PARAMETERS = ("R", "Kp")


@dataclass(frozen=True, eq=False)
class Estimator:
    """An on-line estimator of the family and its nominal model.

    Attributes
    ----------
    config : DiagnosisConfig
        Its forgetting law, window, arming...
    nominal : NominalModel
        Trained on records of ``K`` samples of period ``Ts`` [s].
    Ts : float
    K : int
    """

    config: DiagnosisConfig
    nominal: NominalModel
    Ts: float
    K: int

    @functools.cached_property
    def contiguous(self) -> np.ndarray:
        """The first training run's nominal samples in time order, (n, m) (the
        autocorrelation of the window limits)."""
        t0, t1 = self.config.training_window
        k0 = max(int(round(t0 / self.Ts)), self.config.order.start)
        k1 = min(int(round(t1 / self.Ts)), self.K)
        return self.nominal.samples[: k1 - k0]

    @functools.cached_property
    def q_limit(self) -> float:
        """Limit of the Q statistic of the window mean
        (:func:`fdi_repro.detect.limits.q_limit_window`, the configuration's alpha and gain)."""
        c = self.config
        return q_limit_window(self.nominal.pca, self.contiguous, c.window, c.alpha, c.gain)

    def limit(self, mode: ThresholdMode | float) -> float:
        """The T² limit of mode ``mode`` (:func:`~fdi_repro.schemes.paper.nominal.threshold`)."""
        pca = self.nominal.pca
        cfg = replace(self.config, threshold=mode)
        return threshold(cfg, pca.n_components, self.nominal.samples.shape[0], pca, self.contiguous)


@dataclass(frozen=True, eq=False)
class PaperBase:
    """What the members of the paper's family share (see the module docstring).

    Attributes
    ----------
    estimator : Estimator
        The VFF-RLS estimator of ``estimator.config`` and its nominal model.
    influence : mapping of str to InfluenceMatrix
        ``"central"`` and ``"secant"``, with ``theta_nom`` of the nominal model.
    training : SimRecord
        The fault-free training record (members with an estimator of their own train on it).
    """

    estimator: Estimator
    influence: Mapping[str, InfluenceMatrix]
    training: SimRecord

    @property
    def config(self) -> DiagnosisConfig:
        return self.estimator.config

    @property
    def nominal(self) -> NominalModel:
        return self.estimator.nominal

    @classmethod
    def create(
        cls,
        config: DiagnosisConfig,
        nominal: NominalModel,
        central: InfluenceMatrix,
        secant: InfluenceMatrix,
        training: SimRecord,
    ) -> PaperBase:
        """From parts fitted elsewhere (e.g. :func:`fdi_repro.studies.experiments.setup`)."""
        if not isinstance(training, SimRecord):
            raise ValueError(f"training must be a SimRecord, got {type(training).__name__}")
        if not isinstance(nominal, NominalModel):
            raise ValueError(f"nominal must be a NominalModel, got {type(nominal).__name__}")
        imx = {
            kind: InfluenceMatrix(m.Omega, m.names, nominal.theta_nom)
            for kind, m in (("central", central), ("secant", secant))
        }
        est = Estimator(config, nominal, training.Ts, training.y.shape[1])
        return cls(estimator=est, influence=imx, training=training)

    def estimator_for(self, memory: float | None) -> Estimator:
        """The VFF estimator (``memory=None``) or one of constant ``lambda = 1 - Ts / memory``
        with its own nominal model trained on :attr:`training`."""
        if memory is None:
            return self.estimator
        Ts = self.training.Ts
        cfg = replace(self.config, forgetting=1.0 - Ts / memory)
        return Estimator(cfg, train_nominal(self.training, cfg), Ts, self.training.y.shape[1])


def paper_base(training: SimRecord, loop: LoopConfig, config: DiagnosisConfig) -> PaperBase:
    """Fit :class:`PaperBase`: the nominal model on ``training`` and the influence matrices of
    :data:`PARAMETERS` by simulation of ``loop`` (as :func:`fdi_repro.studies.experiments.setup`
    with its defaults)."""
    if not isinstance(training, SimRecord):
        raise ValueError(f"training must be a SimRecord, got {type(training).__name__}")
    if not isinstance(loop, LoopConfig):
        raise ValueError(f"loop must be a LoopConfig, got {type(loop).__name__}")
    if not isinstance(config, DiagnosisConfig):
        raise ValueError(f"config must be a DiagnosisConfig, got {type(config).__name__}")
    nom_loop = loop.nominal()
    study = influence_study(nom_loop, PARAMETERS, order=config.order)
    central = influence_for(
        influence_spec("central"),
        nom_loop,
        PARAMETERS,
        config.order,
        study,
        config.forgetting,
        config.p0,
    )
    sec = study.secant["1.5"]
    nominal = train_nominal(training, config)
    return PaperBase.create(
        config, nominal, central, InfluenceMatrix(sec.Omega, sec.names), training
    )


@dataclass(frozen=True, eq=False)
class PaperModel:
    """The off-line model of one member of the paper's family.

    Attributes
    ----------
    estimator : Estimator
        The estimator the member runs (shared by the members of one estimator).
    limit : float
        T² limit of the member's detector.
    imx : InfluenceMatrix
        Its influence matrix, ``theta_nom`` of the estimator's nominal model.
    templates : GaussianTemplates or None
        Mahalanobis templates (:func:`fdi_repro.schemes.mahalanobis.fit_gaussian_templates`),
        for the Mahalanobis isolation.
    base_limit : float
        The family's T² limit (its set-up's): the ``"T2 or Q"`` statistic is
        ``max(cd / base_limit, Q / q_limit)``.
    """

    estimator: Estimator
    limit: float
    imx: InfluenceMatrix
    templates: GaussianTemplates | None = None
    base_limit: float = float("nan")

    @property
    def config(self) -> DiagnosisConfig:
        return self.estimator.config

    @property
    def nominal(self) -> NominalModel:
        return self.estimator.nominal

    @property
    def q_limit(self) -> float:
        return self.estimator.q_limit

    @classmethod
    def of(
        cls, nominal: NominalModel, imx: InfluenceMatrix, config: DiagnosisConfig, Ts: float, K: int
    ) -> PaperModel:
        """The model of the paper's scheme from a trained nominal model (its limit) and an
        influence matrix (``theta_nom`` set to the nominal model's)."""
        if not isinstance(nominal, NominalModel):
            raise ValueError(f"nominal must be a NominalModel, got {type(nominal).__name__}")
        if not isinstance(imx, InfluenceMatrix):
            raise ValueError(f"imx must be an InfluenceMatrix, got {type(imx).__name__}")
        if not isinstance(config, DiagnosisConfig):
            raise ValueError(f"cfg must be a DiagnosisConfig, got {type(config).__name__}")
        m = config.order.n_params
        if imx.m != m or nominal.pca.n_features != m:
            raise ValueError(f"imx and nominal must have m = {m} parameters")
        est = Estimator(config, nominal, Ts, K)
        return cls(
            estimator=est,
            limit=nominal.limit,
            imx=InfluenceMatrix(imx.Omega, imx.names, nominal.theta_nom),
            base_limit=nominal.limit,
        )

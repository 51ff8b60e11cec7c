"""The paper's scheme and its variants as one family of :class:`~fdi_repro.schemes.base.Scheme`.

A :class:`PaperScheme` is the paper's scheme (III.C) with, field by field, what a variant
changes: the T² limit, an alarm also on Q, whether a detection is fed back to the RLS, the
influence matrix, the isolation rule (minimum angle, the largest projection of eq. (14), or the
Mahalanobis GLR of :mod:`fdi_repro.isolate.mahalanobis`), the arming (fixed, or per run once
the estimator has settled, :func:`fdi_repro.schemes.settled.settled_arm`) and the forgetting law
(the VFF schedule, or a constant ``lambda = 1 - Ts / memory``).

Every :class:`PaperScheme` belongs to :class:`PaperFamily`, which shares the work of its members:

* off-line (:meth:`PaperFamily.fit_many`): one :class:`~fdi_repro.schemes.paper.models.PaperBase`
  (nominal model, influence matrices) and one nominal model per estimator;
* on-line (:meth:`PaperFamily.run_many`): per estimator, **one** compiled loop
  (:func:`~fdi_repro.schemes.paper.online.online_arx`) with one stacked row per distinct
  detector that feeds back; the members that do not feed back share the open-loop row (no
  alarm at all), their alarms being its statistic through the detector's latch; the settled
  arming reads each run's arming sample off the same open row and runs its rows with it; and
  the isolation, which does not feed back, once per row, rule and influence matrix.

The open row also gives the ROC statistics of the family (first crossings, the module notes of
:mod:`fdi_repro.studies.montecarlo`): ``"T2"``, ``"Q"`` and ``"T2 or Q"`` (``max(cd / T2 limit,
Q / Q limit)``); a constant-forgetting estimator, whose law ignores the detector, gives its
``cd`` as ``"constant-forgetting T2"``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, ClassVar, Literal, get_args

import numpy as np

from ..._validate import check_positive, check_probability
from ...detect.window import latch
from ...ident.rls import ForgettingSchedule
from ...isolate.influence_matrix import InfluenceMatrix
from ...isolate.mahalanobis import mahalanobis_isolation
from ...loop.simulation import LoopConfig, SimRecord
from ..base import SchemeResult
from ..mahalanobis import fit_gaussian_templates
from ..settled import settled_arm
from .config import THRESHOLDS, DiagnosisConfig, ThresholdMode
from .models import INFLUENCE_KINDS, Estimator, PaperBase, PaperModel, paper_base
from .online import isolation_signals, online_arx

__all__ = ["PaperScheme", "PaperFamily", "ISOLATIONS", "ARMINGS", "Isolation", "Arming"]

#: Isolation rules of a member.
Isolation = Literal["angle", "projection", "mahalanobis"]
#: When a member's detector is armed.
Arming = Literal["fixed", "settled"]
#: The values of :data:`Isolation`.
ISOLATIONS: tuple[Isolation, ...] = get_args(Isolation)
#: The values of :data:`Arming`.
ARMINGS: tuple[Arming, ...] = get_args(Arming)


def _flag(value: object, name: str) -> None:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be a bool, got {value!r}")


@dataclass(frozen=True)
class PaperFamily:
    """The family of :class:`PaperScheme` (see the module docstring); all instances are equal."""

    def fit_many(
        self,
        training: SimRecord,
        loop: LoopConfig,
        schemes: Sequence[PaperScheme],
        base: PaperBase | None = None,
    ) -> list[PaperModel]:
        """The models of ``schemes``, sharing one :class:`PaperBase` per configuration.

        Parameters
        ----------
        training : SimRecord
            Fault-free training record (the nominal models).
        loop : LoopConfig
            Nominal loop (the influence matrices are computed by simulating it).
        schemes : sequence of PaperScheme
        base : PaperBase, optional
            Already fitted parts for its configuration (a scheme with ``diagnosis=None`` uses
            it); default :func:`~fdi_repro.schemes.paper.models.paper_base`.
        """
        schemes = list(schemes)
        for s in schemes:
            if not isinstance(s, PaperScheme):
                raise ValueError(f"schemes must be PaperSchemes, got {type(s).__name__}")
        if base is not None and not isinstance(base, PaperBase):
            raise ValueError(f"base must be a PaperBase, got {type(base).__name__}")
        bases: dict[DiagnosisConfig, PaperBase] = {} if base is None else {base.config: base}
        ests: dict[tuple[int, float | None], Estimator] = {}
        out = []
        for s in schemes:
            cfg = s.diagnosis or (DiagnosisConfig() if base is None else base.config)
            if cfg not in bases:
                bases[cfg] = paper_base(training, loop, cfg)
            b = bases[cfg]
            key = (id(b), s.memory)
            if key not in ests:
                ests[key] = b.estimator_for(s.memory)
            est = ests[key]
            if s.isolation in ("angle", "projection"):
                replace(est.config, isolation=s.isolation)  # the rule's own checks
            Om = b.influence[s.influence]
            imx = InfluenceMatrix(Om.Omega, Om.names, est.nominal.theta_nom)
            out.append(
                PaperModel(
                    estimator=est,
                    limit=est.limit(s.threshold),
                    imx=imx,
                    templates=(
                        fit_gaussian_templates(est.nominal, imx)
                        if s.isolation == "mahalanobis"
                        else None
                    ),
                    base_limit=b.nominal.limit,
                )
            )
        return out

    def run_many(
        self,
        records: SimRecord,
        members: Sequence[tuple[PaperScheme, PaperModel]],
        *,
        keep_from: int = 0,
        statistics: bool = False,
        tail_from: int | None = None,
    ) -> list[SchemeResult]:
        """Diagnose ``records`` by every member, sharing the loops and isolations.

        Parameters
        ----------
        records : SimRecord
        members : sequence of (PaperScheme, PaperModel)
        keep_from : int
            First sample whose isolation is needed: ``fi`` from there on (the same as over the
            whole record).
        statistics : bool
            Also simulate the open-loop row for the ROC statistics (free ones are always
            returned).
        tail_from : int, optional
            First sample of ``magnitude``, ``fm`` and ``an`` (default ``keep_from``; the angles
            need trigonometry at every sample they are kept for).

        Returns
        -------
        list of SchemeResult
            In the order of ``members``; ``cost_s`` is the wall time of each estimator's work
            shared equally among its members.
        """
        if not isinstance(records, SimRecord):
            raise ValueError(f"records must be a SimRecord, got {type(records).__name__}")
        members = list(members)
        for s, m in members:
            if not isinstance(s, PaperScheme) or not isinstance(m, PaperModel):
                raise ValueError(
                    "members must be (PaperScheme, PaperModel) pairs, got "
                    f"({type(s).__name__}, {type(m).__name__})"
                )
        N, K = records.y.shape
        if isinstance(keep_from, bool) or not isinstance(keep_from, (int, np.integer)):
            raise ValueError(f"keep_from must be an int, got {keep_from!r}")
        if not 0 <= keep_from < K:
            raise ValueError(f"keep_from must be in [0, {K}), got {keep_from}")
        if tail_from is None:
            tail_from = keep_from
        if isinstance(tail_from, bool) or not isinstance(tail_from, (int, np.integer)):
            raise ValueError(f"tail_from must be an int, got {tail_from!r}")
        if not keep_from <= tail_from < K:
            raise ValueError(f"tail_from must be in [keep_from, {K}), got {tail_from}")
        _flag(statistics, "statistics")
        out: list[SchemeResult | None] = [None] * len(members)
        groups: dict[int, list[int]] = {}
        for i, (_, m) in enumerate(members):
            groups.setdefault(id(m.estimator), []).append(i)
        for idx in groups.values():
            t0 = time.perf_counter()
            results = _run_estimator(
                records, [members[i] for i in idx], int(keep_from), int(tail_from), bool(statistics)
            )
            share = (time.perf_counter() - t0) / len(idx)
            for i, r in zip(idx, results):
                out[i] = replace(r, cost_s=share)
        return [r for r in out if r is not None]


_FAMILY = PaperFamily()


def _row(s: PaperScheme, m: PaperModel) -> tuple[float, float]:
    """The detector of a member's loop row: (T² limit, Q limit or inf)."""
    return float(m.limit), (float(m.q_limit) if s.q else math.inf)


def _run_estimator(
    rec: SimRecord,
    members: list[tuple[PaperScheme, PaperModel]],
    kk: int,
    kt_tail: int,
    statistics: bool,
) -> list[SchemeResult]:
    """:meth:`PaperFamily.run_many` for members of one estimator."""
    est = members[0][1].estimator
    cfg, pca = est.config, est.nominal.pca
    N, K = rec.y.shape
    Ts = rec.Ts
    arm = cfg.arm_step(Ts)
    # first kept estimate: the window deviation needs L - 1 before, the mean since the onset
    # the whole record
    kt = {"window": max(0, kk - cfg.window + 1), "since-onset": 0}.get(cfg.deviation, kk)
    adaptive = isinstance(cfg.forgetting, ForgettingSchedule)  # detections switch its law
    settled_of = {
        (s.settled_fraction, s.settled_latest) for s, _ in members if s.arming == "settled"
    }
    fixed = list(
        dict.fromkeys(_row(s, m) for s, m in members if s.feedback and s.arming == "fixed")
    )
    need_open = (
        (statistics and adaptive) or any(not s.feedback for s, _ in members) or bool(settled_of)
    )
    rows: dict[tuple[Any, ...], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    stats: dict[str, np.ndarray] = {}
    first = members[0][1]
    const = _constant_name(members[0][0]) if not adaptive else ""

    def stacked(keys, arm_at, open_row: bool, tag: tuple[Any, ...]):
        lims = [k[0] for k in keys] + ([math.inf] if open_row else [])
        qlims = [k[1] for k in keys] + ([math.inf] if open_row else [])
        trace = [False] * len(keys) + ([True] if open_row else [])
        if not open_row and not adaptive:
            trace[0] = True  # the open-loop statistic: this law ignores the detector
        res = online_arx(
            rec,
            pca,
            cfg,
            lims,
            qlims,
            arm=arm_at,
            keep_from=kt,
            q_groups=[math.isfinite(q) for q in qlims[: len(keys)]] + [True] * open_row,
            feedback=[True] * len(keys) + [False] * open_row,
            trace=trace,
        )
        for j, k in enumerate(keys):
            r = slice(j * N, (j + 1) * N)
            rows[tag + k] = (res.theta[r], res.fd[r], res.onset[r])
        return res

    cdo = qo = None
    if fixed or need_open:
        res = stacked(fixed, arm, need_open, ("fixed",))
        if need_open:
            cdo, qo = res.cd, res.q
            th_open = res.theta[len(fixed) * N :]
        elif not adaptive:
            stats[const] = res.cd
        del res
    if cdo is not None and qo is not None:
        if adaptive and statistics:
            stats["T2"] = cdo
            stats["Q"] = qo
            stats["T2 or Q"] = np.maximum(cdo / first.base_limit, qo / first.q_limit)
        elif not adaptive:
            stats[const] = cdo
        valid = np.broadcast_to(np.arange(K) >= arm + cfg.window - 1, (N, K))
        for s, m in members:
            if not s.feedback:
                lim, ql = _row(s, m)
                exceed = valid & ((cdo > lim) | (qo > ql))
                rows[("open",) + (lim, ql)] = (th_open, exceed, latch(exceed, valid, cfg.rearm))
        for frac, latest_s in sorted(settled_of):
            latest = min(int(round(latest_s / Ts)), K - 1)
            arm_runs = settled_arm(cdo, est.nominal.limit, cfg.window, arm, max(latest, arm), frac)
            keys = list(
                dict.fromkeys(
                    _row(s, m)
                    for s, m in members
                    if s.arming == "settled"
                    and (s.settled_fraction, s.settled_latest) == (frac, latest_s)
                )
            )
            stacked(keys, arm_runs, False, ("settled", frac, latest_s))
    limits = {
        k: float(v)
        for k, v in (
            ("T2", first.base_limit),
            ("Q", first.q_limit),
            ("T2 or Q", 1.0),
            (const, est.nominal.limit),
        )
        if k in stats
    }
    isolated: dict[tuple[Any, ...], tuple[np.ndarray, ...]] = {}
    out = []
    for s, m in members:
        if not s.feedback:
            key: tuple[Any, ...] = ("open",) + _row(s, m)
        elif s.arming == "settled":
            key = ("settled", s.settled_fraction, s.settled_latest) + _row(s, m)
        else:
            key = ("fixed",) + _row(s, m)
        th, fd, onset = rows[key]
        ik = key + (s.isolation, s.influence, s.margin, s.glr_alpha, s.tolerance)
        if ik not in isolated:
            isolated[ik] = _isolate(s, m, th, fd, onset, kk, kt, kt_tail)
        fi, mag, fm, an = isolated[ik]
        out.append(
            SchemeResult(
                fd=fd,
                onset=onset,
                fi=fi,
                magnitude=mag,
                names=tuple(m.imx.names),
                Ts=Ts,
                cost_s=0.0,
                scheme=s.name,
                fi_from=kk,
                fm=fm,
                an=an,
                statistics=stats,
                statistic_limits=limits,
            )
        )
    return out


def _constant_name(s: PaperScheme) -> str:
    mem = s.memory
    return "constant-forgetting T2" if mem == 120.0 else f"constant-forgetting {mem:g} s T2"


def _isolate(s: PaperScheme, m: PaperModel, th, fd, onset, kk: int, kt: int, k2: int):
    """``(fi, magnitude, fm, an)`` of one member's isolation: ``fi`` from sample ``kk``, the
    others from ``k2``; ``th`` holds the estimates from sample ``kt``."""
    if s.isolation == "mahalanobis":
        assert m.templates is not None  # fitted with the rule
        code, mag = mahalanobis_isolation(
            th[:, kk - kt :] - m.nominal.theta_nom,
            m.templates,
            fd[:, kk:],
            s.margin,
            s.glr_alpha,
            s.tolerance,
        )
        return code, mag[:, k2 - kk :], None, None
    cfg = replace(m.config, isolation=s.isolation)
    an, fm, fi = isolation_signals(
        th,
        fd[:, kt:],
        onset[:, kt:],
        m.imx,
        m.nominal.pca,
        cfg,
        record_from=k2 - kt,
        prior_onset=onset[:, :kt].any(axis=1),
    )
    fi = fi[:, kk - kt :]
    tail = fi[:, k2 - kk :]
    col = np.clip(np.abs(tail) - 1, 0, m.imx.p - 1)
    mag = np.where(tail != 0, np.take_along_axis(fm, col[..., None], -1)[..., 0], np.nan)
    return fi, mag, fm, an


@dataclass(frozen=True)
class PaperScheme:
    """The paper's scheme, or a variant of it (see the module docstring).

    Parameters
    ----------
    name : str
        Registry key and the name of its results.
    description : str
        One line for the tables.
    threshold : str or float
        T² limit mode (:data:`~fdi_repro.schemes.paper.config.THRESHOLDS`) or the limit itself.
    q : bool
        Alarm also when the Q statistic of the window centroid exceeds its limit (the
        window-mean limit, :func:`fdi_repro.detect.limits.q_limit_window`).
    feedback : bool
        Detection onsets switch the RLS to its post-fault law (the paper); False keeps the
        nominal law whatever the detector says.
    influence : {"central", "secant"}
        Influence matrix of the isolation (central derivative, or the chord to the x1.5 fault).
    isolation : {"angle", "projection", "mahalanobis"}
        Minimum angle (II.E), the largest projection of eq. (14) (the same decisions, by its own
        function), or the Mahalanobis GLR of ``Delta theta(k)`` (isolating while the alarm is
        on, with "not yet" and "unknown").
    arming : {"fixed", "settled"}
        Arm at the end of start-up (the paper) or per run once its estimator has settled.
    memory : float or None
        None: the configuration's forgetting law (VFF); a number [s]: constant
        ``lambda = 1 - Ts / memory`` with a nominal model of its own.
    settled_fraction, settled_latest : float
        The settled arming's fraction of the limit and latest arming time [s].
    margin, glr_alpha, tolerance : float
        The Mahalanobis isolation's margin, chi-square level and tolerance
        (:func:`fdi_repro.isolate.mahalanobis.mahalanobis_isolation`).
    diagnosis : DiagnosisConfig or None
        The scheme's configuration; None: the default's, or the set-up's in a Monte Carlo.
    """

    name: str = "paper"
    description: str = "paper: VFF-RLS, T2 limit 35.76, minimum angle, central influence vectors"
    threshold: ThresholdMode | float = "paper"
    q: bool = False
    feedback: bool = True
    influence: str = "central"
    isolation: Isolation = "angle"
    arming: Arming = "fixed"
    memory: float | None = None
    settled_fraction: float = 0.5
    settled_latest: float = 160.0
    margin: float = 9.2
    glr_alpha: float = 1e-3
    tolerance: float = 1.0
    diagnosis: DiagnosisConfig | None = None

    #: The family whose members share their work.
    family: ClassVar[PaperFamily] = _FAMILY
    #: Every member isolates.
    isolates: ClassVar[bool] = True

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.description, str):
            raise ValueError(f"description must be a string, got {self.description!r}")
        thr = self.threshold
        if isinstance(thr, str):
            if thr not in THRESHOLDS:
                raise ValueError(f"threshold must be one of {THRESHOLDS} or a limit, got {thr!r}")
        else:
            object.__setattr__(self, "threshold", check_positive(thr, "threshold"))
        _flag(self.q, "q")
        _flag(self.feedback, "feedback")
        if self.influence not in INFLUENCE_KINDS:
            raise ValueError(f"influence must be one of {INFLUENCE_KINDS}, got {self.influence!r}")
        if self.isolation not in ISOLATIONS:
            raise ValueError(f"isolation must be one of {ISOLATIONS}, got {self.isolation!r}")
        if self.arming not in ARMINGS:
            raise ValueError(f"arming must be one of {ARMINGS}, got {self.arming!r}")
        if self.memory is not None:
            object.__setattr__(self, "memory", check_positive(self.memory, "memory"))
        check_probability(self.settled_fraction, "settled_fraction", open_high=False)
        check_positive(self.settled_latest, "settled_latest")
        check_positive(self.margin, "margin", allow_zero=True)
        check_probability(self.glr_alpha, "glr_alpha")
        check_positive(self.tolerance, "tolerance")
        if self.diagnosis is not None and not isinstance(self.diagnosis, DiagnosisConfig):
            raise ValueError(
                f"diagnosis must be a DiagnosisConfig or None, got {type(self.diagnosis).__name__}"
            )

    @property
    def statistic(self) -> str:
        """The ROC statistic of this member's detector."""
        if self.memory is not None:
            return _constant_name(self)
        return "T2 or Q" if self.q else "T2"

    def fit(self, training: SimRecord, loop: LoopConfig) -> PaperModel:
        """The scheme's model (:meth:`PaperFamily.fit_many` of this scheme alone)."""
        return _FAMILY.fit_many(training, loop, [self])[0]

    def run(self, records: SimRecord, model: PaperModel) -> SchemeResult:
        """The scheme over whole records (:meth:`PaperFamily.run_many` of this scheme alone)."""
        return _FAMILY.run_many(records, [(self, model)])[0]

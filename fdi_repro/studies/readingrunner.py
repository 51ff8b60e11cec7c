"""The runner of the readings search: a reading scored over many seeds (:class:`Runner`).

The runner shares everything a group of readings has in common: the influence matrices and the
nominal model are cached per off-line configuration, the simulated records per loop and fault
model, the on-line loop (VFF-RLS and detector) per detection setting, and only the isolation
pass, which does not feed back, is run per isolation reading, over the samples from ``L`` before
the fault on (the isolation signal before the fault enters no claim).

A reading, its claims and the scores are defined in :mod:`fdi_repro.studies.readings`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from .._validate import check_int
from ..ident.rls import ForgettingSchedule
from ..isolate.influence import influence_for, influence_study
from ..isolate.influence_matrix import InfluenceMatrix
from ..loop.linear import spectral_radius
from ..loop.simulation import LoopConfig, simulate
from ..schemes.paper.config import DiagnosisConfig
from ..schemes.paper.nominal import NominalModel, train_nominal
from ..schemes.paper.online import isolation_signals, online_arx
from .experiments import experiment_config, nominal_model, summaries_from_metrics
from .metrics import run_metrics
from .pipeline import Truths
from .readings import (
    CLAIM_IDS,
    EXPERIMENT_FACTORS,
    MAX_TRAINING_RUNS,
    ClaimScore,
    Reading,
    ReadingParts,
    ReadingResult,
    run_claims,
)
from .results import STATUSES, offline_statuses, relay_tuning

__all__ = ["Runner"]


# =============================================================================== the runner
def _offline_cfg(d: DiagnosisConfig) -> DiagnosisConfig:
    """The fields that shape the off-line model (detection/isolation ones at their defaults)."""
    f = d.forgetting
    return DiagnosisConfig(
        forgetting=replace(f, recover=None) if isinstance(f, ForgettingSchedule) else f,
        p0=d.p0,
        training=d.training,
        training_window=d.training_window,
        threshold=d.threshold,
        n_components=d.n_components,
    )


def _detection_cfg(d: DiagnosisConfig) -> DiagnosisConfig:
    """The fields of the on-line loop (isolation fields at their defaults)."""
    return replace(d, isolation_space="theta", deviation="sample", isolate="latched")


class Runner:
    """Evaluates readings over a fixed set of seeds, sharing what readings have in common.

    Parameters
    ----------
    seeds : sequence of int
        On-line seeds of F1a and F1b (distinct, >= 1).
    parameters : sequence of str
        Influence vectors (the paper's R and Kp).
    """

    def __init__(self, seeds: Sequence[int], parameters=("R", "Kp")) -> None:
        seeds = [check_int(s, "seeds", minimum=0) for s in seeds]
        if not seeds or len(set(seeds)) != len(seeds):
            raise ValueError(f"seeds must be distinct non-negative ints, got {seeds!r}")
        self.seeds = tuple(seeds)
        self.parameters = tuple(parameters)
        self._studies: dict = {}
        self._imx: dict = {}
        self._nominal: dict = {}
        self._offline_claims: dict = {}
        self._loops: dict = {}
        self._records: dict = {}
        self._online: dict = {}

    # ------------------------------------------------------------------ off-line pieces
    def _study(self, loop: LoopConfig, d: DiagnosisConfig):
        key = (loop, d.order)
        if key not in self._studies:
            self._studies[key] = influence_study(loop, self.parameters, order=d.order)
        return self._studies[key]

    def _influence(self, p: ReadingParts, fault: str) -> InfluenceMatrix:
        spec = p.influence.for_fault(EXPERIMENT_FACTORS[fault])
        d = p.diagnosis
        key = (
            p.loop,
            d.order,
            spec,
            d.forgetting if spec.method == "rls-steady" else None,
            d.p0 if spec.method == "rls-steady" else None,
        )
        if key not in self._imx:
            self._imx[key] = influence_for(
                spec, p.loop, self.parameters, d.order, self._study(p.loop, d), d.forgetting, d.p0
            )
        return self._imx[key]

    def _nominal_model(self, p: ReadingParts) -> NominalModel:
        key = (p.loop, _offline_cfg(p.diagnosis), p.theta_nom)
        if key not in self._nominal:
            self._nominal[key] = nominal_model(
                p.loop, p.diagnosis, None, p.theta_nom, self._study(p.loop, p.diagnosis)
            )
        return self._nominal[key]

    def _loop_facts(self, loop: LoopConfig) -> tuple[dict, float]:
        """Relay tuning and the spectral radius with 0.5 R (per loop)."""
        if loop not in self._loops:
            self._loops[loop] = (relay_tuning(loop), spectral_radius(loop.scaled("R", 0.5)))
        return self._loops[loop]

    def _offline(self, p: ReadingParts) -> dict[str, ClaimScore]:
        """Scores of the claims that do not depend on the on-line runs."""
        d = p.diagnosis
        # the threshold sets the limit only: the PCA models (and these claims) do not see it
        key = (p.loop, replace(_offline_cfg(d), threshold="paper"))
        if key in self._offline_claims:
            return self._offline_claims[key]
        n = min(len(self.seeds), MAX_TRAINING_RUNS)
        relay, rho = self._loop_facts(p.loop)
        tseeds = (
            self.seeds[:n] if d.training == "same-run" else [d.training_seed + i for i in range(n)]
        )
        rec = simulate(p.loop.nominal(), list(tseeds))
        ok = {"eigenvalues": 0, "variance_2pc": 0, "two_components": 0}
        for i in range(rec.n_runs):
            pca = train_nominal(rec.run(i), d).pca
            cum = pca.cumulative_variance
            ev2 = float(cum[min(1, cum.size - 1)])
            st = offline_statuses(pca.eigenvalues, ev2, 0, relay, rho)
            for c in ("eigenvalues", "variance_2pc"):
                ok[c] += st[c] == STATUSES[0]
            ok["two_components"] += int(np.argmax(cum >= d.variance)) + 1 == 2
        nom = self._nominal_model(p) if d.training == "separate" else None
        samples = (
            nom.samples.shape[0]
            if nom is not None
            else train_nominal(rec.run(0), d).samples.shape[0]
        )
        fixed = offline_statuses(np.ones(5), 0.0, samples, relay, rho)
        out = {c: ClaimScore(ok[c], n) for c in ok}
        for c in ("f_table", "nominal_samples", "relay_pi", "f1b_unstable"):
            out[c] = ClaimScore(n if fixed[c] == STATUSES[0] else 0, n)
        self._offline_claims[key] = out
        return out

    # ------------------------------------------------------------------ on-line pieces
    def _record(self, p: ReadingParts):
        key = (p.loop, p.ramp)
        if key not in self._records:
            self._records.clear()  # readings come sorted: one record set at a time
            n = len(self.seeds)
            cfgs = [experiment_config("F1a", p.loop, ramp=p.ramp)] * n + [
                experiment_config("F1b", p.loop, ramp=p.ramp)
            ] * n
            self._records[key] = simulate(cfgs, list(self.seeds) * 2)
        return self._records[key]

    def _online_separate(self, p: ReadingParts):
        d = _detection_cfg(p.diagnosis)
        key = (p.loop, p.ramp, d)
        if key not in self._online:
            self._online.clear()
            rec = self._record(p)
            # theta_nom enters the isolation only: the detector's model is the same for both
            nom = self._nominal_model(replace(p, theta_nom="rls-mean"))
            self._online[key] = (rec, online_arx(rec, nom.pca, d, [nom.limit]))
        return self._online[key]

    def run_summaries(self, reading: Reading) -> tuple[list, list]:
        """The per-run summaries of F1a then F1b on every seed (``2 len(seeds)``
        :class:`~fdi_repro.studies.experiments.RunSummary`) and their majority isolation labels."""
        p = reading.parts()
        if p.diagnosis.training == "same-run":
            return self._same_run(p)
        rec, loop = self._online_separate(p)
        return self._isolate(
            p,
            rec,
            self._nominal_model(p),
            loop.theta,
            loop.fd,
            loop.onset,
            np.arange(2 * len(self.seeds)),
        )

    def evaluate(self, reading: Reading, stage: str = "") -> ReadingResult:
        """Run one reading on every seed and score every claim."""
        claims = dict(self._offline(reading.parts()))
        n = len(self.seeds)
        sums, maj = self.run_summaries(reading)
        counts = {c: 0 for c in CLAIM_IDS if c not in claims}
        for i in range(n):
            for c, ok in run_claims(sums[i], sums[n + i], (maj[i], maj[n + i])).items():
                counts[c] += bool(ok)
        claims.update({c: ClaimScore(k, n) for c, k in counts.items()})
        return ReadingResult(reading, claims, stage)

    def _same_run(self, p: ReadingParts):
        """Each seed's pair diagnosed with a model trained on its own nominal stretch (as
        :func:`fdi_repro.studies.results.reproduce` does for one seed)."""
        n = len(self.seeds)
        rec_all = self._record(p)
        study = self._study(p.loop, p.diagnosis)
        d = _detection_cfg(p.diagnosis)
        sums: list = [None] * (2 * n)
        maj: list = [None] * (2 * n)
        for i in range(n):
            idx = np.array([i, n + i])
            pair = rec_all.select(idx)
            nom = nominal_model(p.loop, p.diagnosis, pair, p.theta_nom, study)
            loop = online_arx(pair, nom.pca, d, [nom.limit])
            s_i, m_i = self._isolate(p, pair, nom, loop.theta, loop.fd, loop.onset, idx)
            sums[i], sums[n + i] = s_i
            maj[i], maj[n + i] = m_i
        return sums, maj

    def _isolate(self, p: ReadingParts, rec, nom: NominalModel, theta, fd, onset, rows):
        """Isolation pass and per-run summaries of the runs ``rows`` (F1a rows first, as
        simulated: row ``j`` of ``theta`` is run ``rows[j]`` of the seeds x experiments)."""
        cfg = p.diagnosis
        Ts = rec.Ts
        N, K = fd.shape
        n = len(self.seeds)
        truths = Truths.of_records(rec)  # row j of theta is run j of rec
        kf = int(truths.fault_step.min())
        ntail = int(round(30.0 / Ts))
        k0 = max(0, kf - cfg.window + 1)
        names = self.parameters
        is_f1a = rows < n
        fi = np.zeros((N, K - k0), dtype=np.int64)
        an = np.zeros((N, ntail, len(names)))
        fm = np.zeros((N, ntail, len(names)))
        prior = onset[:, :k0].any(axis=1)
        for fault, mask in (("F1a", is_f1a), ("F1b", ~is_f1a)):
            if not mask.any():
                continue
            imx = self._influence(p, fault)
            imx = InfluenceMatrix(imx.Omega, imx.names, nom.theta_nom)
            # the mean since an onset before k0 needs the samples since then: whole records
            whole = mask & prior if cfg.deviation == "since-onset" else np.zeros(N, bool)
            for sel, start in ((mask & ~whole, k0), (whole, 0)):
                if not sel.any():
                    continue
                a, f, c = isolation_signals(
                    theta[sel, start:],
                    fd[sel, start:],
                    onset[sel, start:],
                    imx,
                    nom.pca,
                    cfg,
                    record_from=K - ntail - start,
                    prior_onset=onset[sel, :start].any(axis=1),
                )
                fi[sel] = c[:, k0 - start :]
                an[sel] = a
                fm[sel] = f
        m = run_metrics(
            onset,
            fd,
            truths.fault_step,
            cfg.arm_step(Ts),
            Ts,
            names,
            truths.codes(names),
            truths.delta,
            fi=fi,
            fi_from=k0,
            fm_tail=fm,
            an_tail=an,
        )
        return summaries_from_metrics(m, names), list(m["label_majority"])

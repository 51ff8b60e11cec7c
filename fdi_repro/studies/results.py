"""The reproduction as data: our numbers beside every number the paper reports.

:func:`reproduce` runs the paper's experiments with the default configuration (the off-line
setup, F1a and F1b, the relay tuning and loop-delay evidence) and :func:`comparison` turns the
result into rows ``(quantity, paper, ours, status, reason)``, each status decided by an explicit
rule stated in the row's reason, so the book's status table and the command's
``comparison.md`` are generated, never typed.

Statuses over many seeds
------------------------
One noise realisation decides little: a claim that holds on seed 7 may fail on seed 8.  Each
row's rule (the pure functions below) is therefore applied to every seed of
:data:`STATUS_SEEDS` (100 on-line noise realisations of F1a and F1b; for the nominal PCA model,
100 training realisations), and :func:`fraction_status` decides the row from the fraction of
seeds: **reproduced** if the rule gives "reproduced" on at least 80 % of them, **partly** if it
gives at least "partly" on at least half, else **not reproduced**.  Rows that do not depend on
the noise (the F table, the sample count, the relay tuning, the linear loop's stability) have
one outcome.  Seed 7 (:data:`fdi_repro.studies.experiments.DEFAULT_SEED`) stays the example run
whose numbers the rows show; it is an illustration, not evidence (it is not a status seed).

The status seeds are disjoint from the seeds that chose the package's defaults: the readings
search (:mod:`fdi_repro.studies.readingsearch`, stored in ``book/data/readings-search.json.gz``)
scored every reading on seeds 0-49 and validated its finalists, among them the latched isolation
that became the default, on seeds 10000-10199.  Statuses judged on those seeds would be judged on
the data that picked the default; :data:`STATUS_SEEDS` are fresh ones.

Two rows hold by construction rather than as findings (:data:`BY_CONSTRUCTION`): the number
of nominal samples follows from the start-up length we chose, and the instability of F1b's loop
is one of the reasons the loop delay d = 5 was chosen.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from ..detect.limits import f_table_lookup, t2_factor
from ..isolate.influence import InfluenceSpec
from ..loop.linear import spectral_radius, ultimate_gain
from ..loop.scenarios import fault_label
from ..loop.simulation import LoopConfig, simulate
from ..loop.tuning import relay_autotune
from ..schemes.paper.config import DiagnosisConfig
from ..schemes.paper.diagnosis import DiagnosisResult
from ..schemes.paper.models import PaperModel
from ..schemes.paper.scheme import PaperScheme
from .experiments import (
    DEFAULT_SEED,
    FAULT_TIME,
    PAPER,
    RunSummary,
    Setup,
    experiment_config,
    nominal_model,
    run_experiments,
    setup,
    summaries_from_metrics,
    summarize,
)
from .metrics import fraction_summary
from .outputs import to_jsonable
from .pipeline import Truths, diagnose_records

__all__ = [
    "Reproduction",
    "reproduce",
    "ComparisonRow",
    "comparison",
    "status_summary",
    "to_json_dict",
    "comparison_markdown",
    "STATUSES",
    "eigenvalue_status",
    "variance_status",
    "f_table_status",
    "sample_count_status",
    "relay_status",
    "instability_status",
    "detection_delay_status",
    "isolation_status",
    "angle_status",
    "magnitude_status",
    "STATUS_SEEDS",
    "relay_tuning",
    "HOLD_FRACTION",
    "PARTLY_FRACTION",
    "fraction_status",
    "ROW_KEYS",
    "BY_CONSTRUCTION",
    "offline_statuses",
    "fault_statuses",
    "Evidence",
    "seed_evidence",
]

STATUSES = ("reproduced", "partly", "not reproduced")

#: The on-line seeds whose fractions decide the statuses: 100 seeds disjoint from those of the
#: readings search that chose the defaults (0-49, validated on 10000-10199) and from the
#: example seed 7 (see the module notes).
STATUS_SEEDS = tuple(range(1000, 1100))
#: A row is reproduced if its rule gives "reproduced" on at least this fraction of the seeds...
HOLD_FRACTION = 0.8
#: ... and partly if it gives at least "partly" on at least this fraction.
PARTLY_FRACTION = 0.5

#: Claim ids of the comparison rows, in table order.
ROW_KEYS = (
    "eigenvalues",
    "variance_2pc",
    "f_table",
    "nominal_samples",
    "relay_pi",
    "f1b_unstable",
    "F1a.detection_delay",
    "F1a.isolation",
    "F1a.angle",
    "F1a.magnitude",
    "F1b.detection_delay",
    "F1b.isolation",
    "F1b.angle",
)

#: Rows that hold by a choice of ours rather than as a finding: claim id -> the choice.
BY_CONSTRUCTION = MappingProxyType(
    {
        "nominal_samples": "the start-up ends at 2 tau_s = 40 s, our choice: 40-840 s then holds "
        "the paper's 2400 samples",
        "f1b_unstable": "the loop delay d = 5 is our choice, and F1b's instability is one of the "
        "reasons for it (d = 4 makes the 0.5R loop stable)",
    }
)


# ------------------------------------------------------------------ the rules, one per row kind
# Pure functions of the numbers only, so each rule can be tested on constructed values; the
# tolerances are the ones the rows' reasons state.


def _three(full: bool, half: bool) -> str:
    """``"reproduced"`` if ``full``, else ``"partly"`` if ``half``, else ``"not reproduced"``."""
    return STATUSES[0] if full else (STATUSES[1] if half else STATUSES[2])


def _within(x: float, ref: float, rel: float) -> bool:
    return abs(x - ref) <= rel * ref


def eigenvalue_status(ours, paper) -> str:
    """Eigenvalues of the nominal PCA (III.C).

    Reproduced: the first three within 25 % of the paper's and the fourth within 50 %;
    partly: the first three only; else not reproduced.  Needs at least four of each.
    """
    ours, paper = np.asarray(ours, dtype=float), np.asarray(paper, dtype=float)
    rel = np.abs(ours[:3] - paper[:3]) / paper[:3]
    first3 = bool(np.all(rel <= 0.25))
    return _three(first3 and abs(ours[3] / paper[3] - 1) <= 0.5, first3)


def variance_status(ours: float, paper: float = 0.89) -> str:
    """Variance explained by two components: reproduced within 3 points, else partly."""
    return _three(abs(ours - paper) <= 0.03, True)


def f_table_status(hits, a: int, n: int) -> str:
    """The printed ``F_alpha(a, n - a)`` (III.C) against an F table.

    ``hits`` are the ``(alpha, df1, df2, F)`` table entries that read as the printed value
    (:func:`fdi_repro.detect.limits.f_table_lookup`).  Reproduced: one of them has the stated
    degrees of freedom ``(a, n - a)``; partly: the value is in the table, with other degrees of
    freedom; not reproduced: it is in no table entry.
    """
    hits = list(hits)
    return _three(any(h[1] == a and h[2] == n - a for h in hits), bool(hits))


def sample_count_status(ours: int, paper: int) -> str:
    """Number of nominal training samples ("around" the paper's): reproduced within 5 %,
    partly within 50 %, else not reproduced."""
    return _three(_within(ours, paper, 0.05), _within(ours, paper, 0.5))


def relay_status(kp, ti, paper_kp: float, paper_ti: float, rel: float = 0.1) -> str:
    """Relay-tuned PI (III.B): ``kp``, ``ti`` hold the values of each tuning rule tried.

    Reproduced: some rule's Kp and some rule's Ti within ``rel`` (10 %) of the paper's;
    partly: only Kp or only Ti; else not reproduced.
    """
    kp_ok = any(_within(x, paper_kp, rel) for x in kp)
    ti_ok = any(_within(x, paper_ti, rel) for x in ti)
    return _three(kp_ok and ti_ok, kp_ok or ti_ok)


def instability_status(rho: float) -> str:
    """F1b "the PI controller cannot stabilize the system": reproduced iff the spectral radius
    of the linear loop exceeds 1."""
    return _three(rho > 1, False)


def detection_delay_status(ours: float | None, paper: float) -> str:
    """Detection delay [s]: reproduced within ``max(2 s, 30 %)`` of the paper's, partly within
    twice that tolerance, else (or if not detected) not reproduced.

    A detection an order of magnitude sooner than the paper's (F1a: 2.7 s against 30 s) is a
    different mechanism, not a part of the paper's result: not reproduced.
    """
    if ours is None:
        return STATUSES[2]
    tol = max(2.0, 0.3 * paper)
    return _three(abs(ours - paper) <= tol, abs(ours - paper) <= 2 * tol)


def isolation_status(
    first_correct_s: float | None, correct_fraction: float | None, final_label: str, want: str
) -> str:
    """Isolation of the fault as ``want`` (e.g. ``"R+"``) within 1 s of detection.

    Reproduced: first correct isolation at most 1 s after the detection and correct on at least
    half of the detected samples; partly: correct at some time, and on at least half of the
    samples or at the end of the run (``final_label``); else not reproduced.
    """
    most = (correct_fraction or 0.0) >= 0.5
    found = first_correct_s is not None
    return _three(
        first_correct_s is not None and first_correct_s <= 1.0 and most,
        found and (most or final_label == want),
    )


def angle_status(ours: float | None, target: float) -> str:
    """Final angle to ``Omega_R``: reproduced within 15 deg, partly within 45 deg."""
    if ours is None:
        return STATUSES[2]
    dev = abs(ours - target)
    return _three(dev <= 15, dev <= 45)


def magnitude_status(ours: float | None, paper: float, true: float) -> str:
    """Eq. (12) fault magnitude: reproduced within 0.15 of the paper's estimate, partly with the
    sign of the true fault, else not reproduced."""
    if ours is None:
        return STATUSES[2]
    return _three(abs(ours - paper) <= 0.15, bool(np.sign(ours) == np.sign(true)))


def fraction_status(statuses) -> str:
    """A row's status from its per-seed statuses (see the module notes).

    Reproduced: "reproduced" on at least :data:`HOLD_FRACTION` (80 %) of the seeds; partly: at
    least "partly" on at least :data:`PARTLY_FRACTION` (50 %); else not reproduced.
    """
    st = list(statuses)
    if not st or any(x not in STATUSES for x in st):
        raise ValueError(f"statuses must be a non-empty sequence of {STATUSES}, got {statuses!r}")
    n = len(st)
    ok = sum(x == STATUSES[0] for x in st)
    half = sum(x != STATUSES[2] for x in st)
    return _three(ok >= HOLD_FRACTION * n, half >= PARTLY_FRACTION * n)


def offline_statuses(
    eigenvalues, explained_2pc: float, n_samples: int, relay: dict, rho_half_r: float
) -> dict:
    """Statuses of the rows that do not depend on the on-line runs, keyed by :data:`ROW_KEYS`.

    ``eigenvalues`` and ``explained_2pc`` of one nominal PCA model; ``relay`` as
    :attr:`Reproduction.relay`; ``rho_half_r`` the spectral radius with ``0.5 R``.
    """
    ah, zn = relay["astrom_hagglund"], relay["ziegler_nichols"]
    return {
        "eigenvalues": eigenvalue_status(eigenvalues, PAPER["eigenvalues"]),
        "variance_2pc": variance_status(explained_2pc, PAPER["explained_variance_2pc"]),
        "f_table": f_table_status(
            f_table_lookup(PAPER["F"], a=PAPER["n_components"]),
            PAPER["n_components"],
            PAPER["window"],
        ),
        "nominal_samples": sample_count_status(n_samples, PAPER["n_nominal_samples"]),
        "relay_pi": relay_status(
            (ah["Kp"], zn["Kp"]), (ah["Ti"], zn["Ti"]), PAPER["Kp"], PAPER["Ti"]
        ),
        "f1b_unstable": instability_status(rho_half_r),
    }


def fault_statuses(name: str, sm: RunSummary) -> dict:
    """Statuses of the rows of experiment ``name`` ("F1a" or "F1b") for one run's summary,
    keyed by :data:`ROW_KEYS`."""
    if name not in ("F1a", "F1b"):
        raise ValueError(f"name must be 'F1a' or 'F1b', got {name!r}")
    p = PAPER[name]
    want = fault_label(p["isolated_parameter"], p["isolated_sign"])
    out = {
        f"{name}.detection_delay": detection_delay_status(
            sm.detection_delay_s, p["detection_delay_s"]
        ),
        f"{name}.isolation": isolation_status(
            sm.isolation_after_detection_s, sm.correct_fraction, _iso_label(sm), want
        ),
        f"{name}.angle": angle_status(sm.final_angles_deg.get("R"), p["final_angle_deg"]),
    }
    if "fault_magnitude" in p:
        out[f"{name}.magnitude"] = magnitude_status(
            sm.fault_magnitude, p["fault_magnitude"], p["true_magnitude"]
        )
    return out


@dataclass(frozen=True, eq=False)
class Evidence:
    """Per-seed evidence behind the statuses.

    Attributes
    ----------
    seeds : tuple of int
        On-line seeds of F1a and F1b.
    training_seeds : tuple of int
        Seeds of the nominal training runs of the off-line rows (the eigenvalues).
    summaries : dict of str -> list of RunSummary
        ``"F1a"``/``"F1b"`` -> one summary per seed.
    eigenvalues : ndarray, shape (len(training_seeds), m)
    explained_2pc : ndarray, shape (len(training_seeds),)
    statuses : dict of str -> tuple of str
        :data:`ROW_KEYS` -> the row's status on each seed (one entry for the rows that do not
        depend on the noise).
    """

    seeds: tuple
    training_seeds: tuple
    summaries: dict
    eigenvalues: np.ndarray
    explained_2pc: np.ndarray
    statuses: dict

    def fraction(self, key: str, at_least: str = STATUSES[0]) -> dict:
        """``{"value", "ci", "k", "n"}`` of the seeds on which row ``key``'s rule gives at least
        ``at_least`` (``"reproduced"``, the strict reading, or ``"partly"``)."""
        if at_least not in STATUSES[:2]:
            raise ValueError(f"at_least must be one of {STATUSES[:2]}, got {at_least!r}")
        ok = STATUSES[: STATUSES.index(at_least) + 1]
        return fraction_summary([x in ok for x in self.statuses[key]])


def _training_records(loop: LoopConfig, diagnosis: DiagnosisConfig, seeds):
    """One fault-free training record per seed (simulated as one batch)."""
    rec = simulate(loop.nominal(), list(seeds))
    return [rec.run(i) for i in range(rec.n_runs)]


def _fault_summaries(s: Setup, seeds: tuple[int, ...], ramp: float) -> dict[str, list]:
    """F1a and F1b on every seed, diagnosed by the paper's scheme through the one composition
    (:func:`fdi_repro.studies.pipeline.diagnose_records`): one batch with the set-up's nominal
    model, or, with ``training="same-run"``, each seed's pair with a model trained on its own
    nominal stretch (as :func:`fdi_repro.studies.experiments.run_experiments` does)."""
    n = len(seeds)
    cfg = s.diagnosis
    configs = [experiment_config(f, s.loop, ramp=ramp) for f in ["F1a"] * n + ["F1b"] * n]
    runs = list(seeds) * 2
    scheme = PaperScheme(diagnosis=cfg, isolation=cfg.isolation)
    arm = cfg.arm_step(s.loop.Ts)
    groups = [list(range(2 * n))] if cfg.training != "same-run" else [[i, n + i] for i in range(n)]
    out: list = [None] * (2 * n)
    for idx in groups:
        rec = simulate([configs[i] for i in idx], [runs[i] for i in idx])
        nominal = (
            s.nominal
            if cfg.training != "same-run"
            else nominal_model(s.loop, cfg, rec, s.theta_nom, s.influence)
        )
        model = PaperModel.of(nominal, s.imx, cfg, rec.Ts, rec.y.shape[1])
        dg = diagnose_records(
            rec, Truths.of_records(rec), [scheme], {scheme.name: model}, arm, keep_from=0
        )
        for i, sm in zip(idx, summaries_from_metrics(dg.metrics[scheme.name], s.imx.names)):
            out[i] = sm
    return {"F1a": out[:n], "F1b": out[n:]}


def seed_evidence(
    s: Setup, seeds, relay: dict, rho_half_r: float, ramp: float = 0.0, training_seeds=None
) -> Evidence:
    """Apply every row's rule to F1a and F1b on each of ``seeds`` (see the module notes).

    The off-line rows are judged on the models trained on ``training_seeds`` (default: the
    seeds ``diagnosis.training_seed + i``; with ``training="same-run"`` the on-line seeds,
    whose fault-free stretch is the training data).  With ``training="same-run"`` each seed's
    pair of runs is diagnosed on its own, as :func:`reproduce` does for one seed.
    """
    seeds = tuple(int(x) for x in seeds)
    if not seeds:
        raise ValueError("seeds must not be empty")
    cfg = s.diagnosis
    if training_seeds is None:
        training_seeds = (
            seeds
            if cfg.training == "same-run"
            else tuple(cfg.training_seed + i for i in range(len(seeds)))
        )
    training_seeds = tuple(int(x) for x in training_seeds)
    eig, ev2 = [], []
    for rec in _training_records(s.loop, cfg, training_seeds):
        pca = nominal_model(s.loop, cfg, rec, s.theta_nom, s.influence).pca
        eig.append(pca.eigenvalues)
        ev2.append(float(pca.cumulative_variance[min(1, pca.eigenvalues.size - 1)]))
    sums = _fault_summaries(s, seeds, ramp)
    statuses: dict = {k: [] for k in ROW_KEYS}
    fixed = offline_statuses(
        s.nominal.pca.eigenvalues, 0.0, s.nominal.samples.shape[0], relay, rho_half_r
    )
    for k in ("f_table", "nominal_samples", "relay_pi", "f1b_unstable"):
        statuses[k].append(fixed[k])
    for e, v in zip(eig, ev2):
        st = offline_statuses(e, v, s.nominal.samples.shape[0], relay, rho_half_r)
        statuses["eigenvalues"].append(st["eigenvalues"])
        statuses["variance_2pc"].append(st["variance_2pc"])
    for name in ("F1a", "F1b"):
        for sm in sums[name]:
            for k, v in fault_statuses(name, sm).items():
                statuses[k].append(v)
    return Evidence(
        seeds=seeds,
        training_seeds=training_seeds,
        summaries=sums,
        eigenvalues=np.array(eig),
        explained_2pc=np.array(ev2),
        statuses={k: tuple(v) for k, v in statuses.items()},
    )


@dataclass(frozen=True, eq=False)
class Reproduction:
    """Everything :func:`reproduce` measured.

    Attributes
    ----------
    seed : int
        Seed of the example F1a/F1b runs (the training run has ``diagnosis.training_seed``).
    setup : Setup
        Nominal model and influence matrices.
    result : DiagnosisResult
        Run 0 = F1a, run 1 = F1b (the example seed).
    summaries : dict of str -> RunSummary
        Of the example runs.
    relay : dict
        Relay-tuned PI for the default loop (both rules) and the exact ultimate gain/period.
    rho : dict
        Spectral radius of the linear loop with the paper's PI for R, 1.5R, 0.5R.
    evidence : Evidence
        The rows' rules on every seed of the statuses (:func:`seed_evidence`).
    ramp : float
        Duration of the faults' drift [s] (0: abrupt, the paper's).
    """

    seed: int
    setup: Setup
    result: DiagnosisResult
    summaries: dict
    relay: dict
    rho: dict
    evidence: Evidence
    ramp: float = 0.0


def relay_tuning(loop: LoopConfig) -> dict:
    """The relay experiment of III.B on ``loop`` by both rules, and the exact ultimate gain.

    ``{"astrom_hagglund": {Kp, Ti, Ku, Tu}, "ziegler_nichols": {...}, "exact_Ku", "exact_Tu"}``;
    where the relay cannot oscillate at this operating point (the actuator saturates) the
    tuned values are NaN and ``"error"`` says why (the relay row is then not reproduced).
    """
    Ku, Tu = ultimate_gain(loop)
    out: dict[str, Any] = {"exact_Ku": Ku, "exact_Tu": Tu}
    for key, rule in (
        ("astrom_hagglund", "modified-ziegler-nichols"),
        ("ziegler_nichols", "ziegler-nichols"),
    ):
        try:
            r = relay_autotune(loop, rule=rule)
            out[key] = {"Kp": r.Kp, "Ti": r.Ti, "Ku": r.Ku, "Tu": r.Tu}
        except ValueError as exc:
            nan = float("nan")
            out[key] = {"Kp": nan, "Ti": nan, "Ku": nan, "Tu": nan}
            out["error"] = str(exc)
    return out


def reproduce(
    seed: int = DEFAULT_SEED,
    loop: LoopConfig = LoopConfig(),
    diagnosis: DiagnosisConfig = DiagnosisConfig(),
    influence: str | InfluenceSpec = "central",
    *,
    theta_nom: str = "rls-mean",
    ramp: float = 0.0,
    seeds=STATUS_SEEDS,
) -> Reproduction:
    """Run the paper's experiments F1a and F1b (batched) with the given configuration.

    Parameters
    ----------
    seed : int
        The example run (its numbers are shown in the comparison rows).
    loop, diagnosis, influence, theta_nom
        The reading (see :func:`fdi_repro.studies.experiments.setup`).
    ramp : float
        The faults as linear drifts of this many seconds (0: abrupt, the paper's).
    seeds : sequence of int
        Seeds whose fractions decide the statuses (:data:`STATUS_SEEDS`); empty = the example
        seed alone (one run decides, as a quick check).
    """
    s = setup(loop, diagnosis, influence=influence, theta_nom=theta_nom)
    res = run_experiments(["F1a", "F1b"], [seed, seed], s, ramp=ramp)
    summaries = {"F1a": summarize(res, 0), "F1b": summarize(res, 1)}
    relay = relay_tuning(loop)
    rho = {
        "R": spectral_radius(loop),
        "1.5R": spectral_radius(loop.scaled("R", 1.5)),
        "0.5R": spectral_radius(loop.scaled("R", 0.5)),
    }
    seeds = tuple(seeds)
    if seeds:
        ev = seed_evidence(s, seeds, relay, rho["0.5R"], ramp)
    else:
        ev = seed_evidence(
            s, (seed,), relay, rho["0.5R"], ramp, training_seeds=(diagnosis.training_seed,)
        )
    return Reproduction(
        seed=seed,
        setup=s,
        result=res,
        summaries=summaries,
        relay=relay,
        rho=rho,
        evidence=ev,
        ramp=ramp,
    )


@dataclass(frozen=True)
class ComparisonRow:
    """One reported number: the paper's value, ours, the status and why."""

    section: str
    quantity: str
    paper: str
    ours: str
    status: str
    reason: str


def _fmt(x, nd=2) -> str:
    if x is None:
        return "none"
    if isinstance(x, str):
        return x
    return f"{x:.{nd}f}"


def _iso_label(summary: RunSummary) -> str:
    return fault_label(summary.isolated_parameter, summary.isolated_sign or 0)


def _seed_note(ev: Evidence, key: str) -> str:
    """``"; rule met on k/n seeds (p %, 95 % CI a-b %)"`` or the note of a noise-free row."""
    st = ev.statuses[key]
    if len(st) == 1 and key in ("f_table", "nominal_samples", "relay_pi", "f1b_unstable"):
        return "; the same on every seed (no noise involved)"
    f, h = ev.fraction(key), ev.fraction(key, "partly")
    what = "training runs" if key in ("eigenvalues", "variance_2pc") else "seeds"

    def ci(d: dict) -> str:
        lo, hi = d["ci"]
        return f"{100 * d['value']:.0f} %, 95 % CI {100 * lo:.0f}-{100 * hi:.0f} %"

    return (
        f"; rule met on {f['k']}/{f['n']} {what} ({ci(f)}), at least partly on "
        f"{h['k']}/{h['n']} ({ci(h)})"
    )


def comparison(rep: Reproduction) -> list[ComparisonRow]:
    """Every number the paper reports beside ours, each with a status decided by a stated rule.

    ``ours`` shows the example run (``rep.seed``) and the fraction of seeds on which the row's
    rule is met; the status is :func:`fraction_status` of the per-seed statuses.
    """
    rows: list[ComparisonRow] = []
    s = rep.setup
    ev = rep.evidence
    pca = s.nominal.pca
    eig = pca.eigenvalues
    paper_eig = np.array(PAPER["eigenvalues"])
    rel = np.abs(eig[:3] - paper_eig[:3]) / paper_eig[:3]
    agg = (
        "; status: reproduced if the rule is met on >= 80 % of the seeds, partly if it is at "
        "least partly met on >= 50 %"
    )

    def add(key, section, quantity, paper, ours, reason):
        rows.append(
            ComparisonRow(
                section,
                quantity,
                paper,
                ours + _seed_note(ev, key),
                fraction_status(ev.statuses[key]),
                reason
                + (
                    f"; holds by construction: {BY_CONSTRUCTION[key]}"
                    if key in BY_CONSTRUCTION
                    else ""
                )
                + agg,
            )
        )

    add(
        "eigenvalues",
        "III.C",
        "eigenvalues of the nominal PCA",
        " ".join(f"{v:.3g}" for v in paper_eig),
        " ".join(f"{v:.3g}" for v in eig)
        + "; median over the training runs "
        + " ".join(f"{v:.3g}" for v in np.median(ev.eigenvalues, axis=0)),
        f"example run: first three within {100 * rel.max():.0f} % (rule: 25 %); "
        f"fourth {eig[3]:.3g} vs 0.139 (rule: 50 %); the fifth is ~0 in both: the static-gain "
        f"constraint A(1) = B(1) of the closed loop makes the parameters linearly dependent",
    )
    ev2 = float(pca.cumulative_variance[1])
    add(
        "variance_2pc",
        "III.C",
        "variance explained by 2 PCs",
        "89 %",
        f"{100 * ev2:.1f} %; median {100 * np.median(ev.explained_2pc):.1f} %",
        "rule: within 3 points; the percent-variance test (80 %) keeps a = "
        f"{pca.n_components} as in the paper",
    )
    hits = f_table_lookup(PAPER["F"], a=PAPER["n_components"])
    hit_txt = ", ".join(f"F_{h[0]:g}({h[1]},{h[2]})" for h in hits) or "no table entry"
    add(
        "f_table",
        "III.C",
        "F_alpha(a, n-a) for n = L = 15, a = 2",
        "12.97",
        hit_txt,
        f"12.97 is {hit_txt} (alpha = 0.001 with 12 denominator d.o.f.), not F(2, 13) = 12.31 "
        f"as n = 15, a = 2 would give; threshold used = eq. (7) factor {t2_factor(2, 15):.3f} "
        f"x 12.97 x 1.2 = {s.nominal.limit:.2f}",
    )
    add(
        "nominal_samples",
        "III.C",
        "nominal samples for the PCA model",
        "around 2400",
        f"{s.nominal.samples.shape[0]}",
        "40-840 s of a fault-free run: start-up ends at 2 tau_s = 40 s (our choice, stated)",
    )
    ah, zn = rep.relay["astrom_hagglund"], rep.relay["ziegler_nichols"]
    d = s.loop.delay
    add(
        "relay_pi",
        "III.B",
        "relay-tuned PI (Kp, Ti)",
        "1.69, 6.42 s",
        f"{ah['Kp']:.2f}, {ah['Ti']:.2f} s (0.4Ku/0.8Tu); {zn['Kp']:.2f}, {zn['Ti']:.2f} s (Z-N)",
        f"relay on the simulated loop with delay d = {d}; rule: within 10 % by either rule; "
        f"exact ultimate gain {rep.relay['exact_Ku']:.2f}, period {rep.relay['exact_Tu']:.2f} s",
    )
    add(
        "f1b_unstable",
        "IV",
        "F1b (0.5R): PI cannot stabilise the loop",
        "unstable",
        f"spectral radius {rep.rho['0.5R']:.3f}",
        f"linear loop with the paper's PI and d = {d}: {rep.rho['R']:.3f} (R), "
        f"{rep.rho['1.5R']:.3f} (1.5R), {rep.rho['0.5R']:.3f} (0.5R); rule: > 1",
    )
    names = s.imx.names
    sep = s.imx.angle_between(names[0], names[1]) if len(names) > 1 else float("nan")
    for name in ("F1a", "F1b"):
        sm: RunSummary = rep.summaries[name]
        p = PAPER[name]
        dd = sm.detection_delay_s
        st = detection_delay_status(dd, p["detection_delay_s"])
        why = {
            "reproduced": "within max(2 s, 30 %)",
            "partly": "within twice max(2 s, 30 %) of the paper's delay",
            "not reproduced": "not detected"
            if dd is None
            else "detected, but outside twice max(2 s, 30 %) of the paper's delay",
        }[st]
        add(
            f"{name}.detection_delay",
            "IV",
            f"{name}: detection delay",
            f"{p['detection_delay_s']:g} s",
            _fmt(dd, 1) + (" s" if dd is not None else ""),
            f"rule: within max(2 s, 30 %) (partly: within twice that); seed {rep.seed}: {why}; "
            f"false alarms before the fault: {sm.false_alarms_before_fault}",
        )
        want = fault_label(p["isolated_parameter"], p["isolated_sign"])
        ia = sm.isolation_after_detection_s
        cf = sm.correct_fraction or 0.0
        add(
            f"{name}.isolation",
            "IV",
            f"{name}: isolated as {want} within 1 s of detection",
            f"{want}, <= 1 s",
            f"{_iso_label(sm)} at end; first correct {_fmt(ia, 1)}"
            + (" s after detection" if ia is not None else "")
            + f"; correct on {100 * cf:.0f} % of detected samples",
            "rule: first correct <= 1 s and correct on most detected samples (partly: correct "
            f"later, on most samples or at the end); Omega_R and Omega_Kp are {sep:.0f} deg "
            f"apart: R+ is within {180 - sep:.0f} deg of Kp- (and R- of Kp+)",
        )
        ang = sm.final_angles_deg.get("R")
        target = p["final_angle_deg"]
        add(
            f"{name}.angle",
            "IV",
            f"{name}: angle to Omega_R tends to",
            f"{target:g} deg",
            f"{_fmt(ang, 0)} deg",
            "mean of the last 30 s; rule: within 15 deg (partly: 45 deg)",
        )
        if "fault_magnitude" in p:
            fm = sm.fault_magnitude
            add(
                f"{name}.magnitude",
                "IV",
                f"{name}: estimated fault magnitude (eq. 12)",
                f"about {p['fault_magnitude']:g} (true {p['true_magnitude']:g})",
                _fmt(fm, 2),
                "mean over the last 30 s on Omega_R; rule: within 0.15 of 0.6 (partly: right sign)",
            )
    return rows


def status_summary(rep: Reproduction) -> list[dict]:
    """The rows of :func:`comparison` as data, for the status tables of the book.

    One dict per row, in :data:`ROW_KEYS` order: ``key``, ``section``, ``quantity``, ``paper``,
    ``example`` (the example seed's value, the row's ``ours`` without its note on the seeds),
    ``strict`` and ``partly`` (``{"value", "ci", "k", "n"}`` of the seeds on which the rule gives
    "reproduced", and at least "partly"; None for a row that does not depend on the noise),
    ``status``, ``by_construction`` (the choice of ours the row follows from, or None; see
    :data:`BY_CONSTRUCTION`) and ``reason``.
    """
    ev = rep.evidence
    out = []
    for key, row in zip(ROW_KEYS, comparison(rep)):
        note = _seed_note(ev, key)
        noise_free = len(ev.statuses[key]) == 1 and "no noise involved" in note
        out.append(
            {
                "key": key,
                "section": row.section,
                "quantity": row.quantity,
                "paper": row.paper,
                "example": row.ours[: len(row.ours) - len(note)],
                "strict": None if noise_free else ev.fraction(key),
                "partly": None if noise_free else ev.fraction(key, "partly"),
                "status": row.status,
                "by_construction": BY_CONSTRUCTION.get(key),
                "reason": row.reason,
            }
        )
    return out


def to_json_dict(rep: Reproduction) -> dict:
    """The ``results.json`` content of ``fdi-repro reproduce``."""
    s = rep.setup
    pca = s.nominal.pca
    out = {
        "eigenvalues": pca.eigenvalues.tolist(),
        "explained_variance_2pc": float(pca.cumulative_variance[1]),
        "n_components": int(pca.n_components),
        "t2_threshold": float(s.nominal.limit),
        "theta_nom": s.nominal.theta_nom.tolist(),
        "influence_matrix": {
            "names": list(s.imx.names),
            "Omega": s.imx.Omega.tolist(),
            "angle_between_deg": (s.imx.angle_between(*s.imx.names[:2]) if s.imx.p > 1 else None),
        },
        "relay_tuning": rep.relay,
        "spectral_radius": rep.rho,
        "config": {
            "loop": s.loop,
            "diagnosis": s.diagnosis,
            "seed": rep.seed,
            "training_seed": s.diagnosis.training_seed,
            "fault_time_s": FAULT_TIME,
            "loop_delay_samples": s.loop.delay,
        },
        "paper": PAPER,
        "comparison": [asdict(r) | {"claim": k} for k, r in zip(ROW_KEYS, comparison(rep))],
        "evidence": _evidence_json(rep.evidence),
    }
    for name, sm in rep.summaries.items():
        d = sm.to_dict()
        out[name] = d
    return to_jsonable(out)


def _evidence_json(ev: Evidence) -> dict:
    """The per-seed numbers behind the statuses (``results.json``'s ``evidence``)."""
    return {
        "seeds": list(ev.seeds),
        "training_seeds": list(ev.training_seeds),
        "hold_fraction": HOLD_FRACTION,
        "partly_fraction": PARTLY_FRACTION,
        "runs": {name: [sm.to_dict() for sm in sums] for name, sums in ev.summaries.items()},
        "eigenvalues": ev.eigenvalues.tolist(),
        "explained_variance_2pc": ev.explained_2pc.tolist(),
        "fractions": {k: ev.fraction(k) for k in ROW_KEYS},
    }


def comparison_markdown(rep: Reproduction) -> str:
    """The ``comparison.md`` table: paper beside ours, status and a one-line reason."""
    n = len(rep.evidence.seeds)
    lines = [
        f"# Reproduction report (example seed {rep.seed}, statuses over {n} seeds, "
        f"loop delay d = {rep.setup.loop.delay})",
        "",
        "| section | quantity | paper | ours | status | reason |",
        "|---|---|---|---|---|---|",
    ]
    for r in comparison(rep):
        lines.append(
            f"| {r.section} | {r.quantity} | {r.paper} | {r.ours} | **{r.status}** | {r.reason} |"
        )
    counts = {s: sum(r.status == s for r in comparison(rep)) for s in STATUSES}
    lines += ["", ", ".join(f"{v} {k}" for k, v in counts.items())]
    return "\n".join(lines) + "\n"


def dumps(rep: Reproduction) -> str:
    """``results.json`` as text."""
    return json.dumps(to_json_dict(rep), indent=2, sort_keys=False)

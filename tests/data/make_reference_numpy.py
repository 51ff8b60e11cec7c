"""Reference outputs of the pre-kernel (numpy) implementation, for the equivalence test."""

import time

import numpy as np

from fdi_repro.studies import experiments as ex
from fdi_repro.studies import montecarlo as mc

t = time.time()
s = ex.setup()
names = ["F1a", "F1b", "nominal"]
seeds = [7, 8, 9]
N = [n for n in names for _ in seeds]
S = [sd for _ in names for sd in seeds]
res = ex.run_experiments(N, S, s)
out = dict(
    names=np.array(N),
    seeds=np.array(S),
    y=res.record.y,
    u=res.record.u,
    r=res.record.r,
    x=res.record.x,
    theta=res.theta,
    tau=res.tau,
    cd=res.cd,
    fd=res.fd,
    onset=res.onset,
    an=res.an,
    fm=res.fm,
    fi=res.fi,
    scores=res.scores,
    pca_mean=s.nominal.pca.mean,
    pca_eig=s.nominal.pca.eigenvalues,
    limit=np.array(s.nominal.limit),
    omega=s.imx.Omega,
    theta_nom=s.imx.theta_nom,
)
# constant forgetting diagnose (arms at 7: the bug) and the montecarlo per-run table

r = mc.run_montecarlo(20, seed=7)
for k, v in r.table.items():
    out["mc_" + k] = np.asarray(v.astype(str) if v.dtype == object else v)
for m, d in r.roc.items():
    for kk, v in d.items():
        out[f"mcroc_{m}_{kk}"] = v
np.savez_compressed("/work/baseline/reference_numpy.npz", **out)
print("done", time.time() - t)

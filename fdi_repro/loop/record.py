"""The record of a batch of simulated runs (:func:`fdi_repro.loop.simulation.simulate`): the
signals of ``N`` runs of ``K`` samples, the true fault signal, and the configuration and seed of
each run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from .simulation import LoopConfig

__all__ = ["SimRecord", "Seed"]

#: What seeds one run's noise: a non-negative integer or a numpy Generator.
Seed = int | np.integer[Any] | np.random.Generator


@dataclass(frozen=True, eq=False)
class SimRecord:
    """Result of :func:`simulate` for ``N`` runs of ``K`` samples.

    Two records are equal (``==``) when their arrays are equal element by element
    (:func:`numpy.array_equal`) and their configurations and seeds are equal: what
    :func:`simulate` promises for the same configurations and seeds.  A record is not
    hashable (its arrays are mutable).

    Attributes
    ----------
    t : ndarray, shape (K,)
        Sample instants ``k Ts`` [s].
    r, y, u : ndarray, shape (N, K)
        Reference (with dither), measured output (with noise), controller output (as the D/A
        delivers it: quantised when ``da_bits`` is set).
    x : ndarray, shape (N, K, nx)
        Physical plant state at the sample instants (``[i_a, omega]`` for the DC motor).
    fault : ndarray of int8, shape (N, K)
        True fault signal (:meth:`~fdi_repro.loop.simulation.LoopConfig.fault_signal`): at each
        sample the sign (+1 increase, -1 decrease) of the fault in force, 0 when none is
        (before the first fault and after an intermittent fault's end); with several in force
        (a joint fault) the sign of the one that started first.  The whole schedule is in
        ``configs[i].faults``.
    configs : tuple of fdi_repro.loop.simulation.LoopConfig
        Configuration of each run.
    seeds : tuple of int or numpy.random.Generator
        The seed or generator each run was given.
    """

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray
    x: np.ndarray
    fault: np.ndarray
    configs: tuple[LoopConfig, ...]
    seeds: tuple[Seed, ...]

    __hash__ = None  # type: ignore[assignment]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SimRecord):
            return NotImplemented
        arrays = ("t", "r", "y", "u", "x", "fault")
        return (
            all(np.array_equal(getattr(self, a), getattr(other, a)) for a in arrays)
            and self.configs == other.configs
            and self.seeds == other.seeds
        )

    @property
    def n_runs(self) -> int:
        return self.y.shape[0]

    @property
    def Ts(self) -> float:
        return self.configs[0].Ts

    def run(self, i: int) -> SimRecord:
        """The single-run record of run ``i`` (arrays keep a leading axis of length 1)."""
        return self.select([i])

    def select(self, runs: Sequence[int]) -> SimRecord:
        """The record of the runs ``runs`` (indices into this batch), in that order."""
        idx = np.asarray(runs, dtype=np.int64)
        if idx.ndim != 1 or np.any((idx < -self.n_runs) | (idx >= self.n_runs)):
            raise ValueError(f"runs must be a sequence of run indices below {self.n_runs}")
        return replace(
            self,
            r=self.r[idx],
            y=self.y[idx],
            u=self.u[idx],
            x=self.x[idx],
            fault=self.fault[idx],
            configs=tuple(self.configs[j] for j in idx),
            seeds=tuple(self.seeds[j] for j in idx),
        )

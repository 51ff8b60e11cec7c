"""The compiled engine: every per-sample recursion of the scheme, once, as numba kernels.

This is the bottom of the package: it imports only numpy and numba, knows nothing of the
configuration objects, and trusts its inputs.  The stages above it (:mod:`fdi_repro.loop`,
:mod:`fdi_repro.ident`, :mod:`fdi_repro.detect`, :mod:`fdi_repro.isolate`,
:mod:`fdi_repro.schemes`) validate their arguments, turn them into contiguous
``float64``/``int64``/``bool`` arrays of the shapes documented here, call a kernel and interpret
its outputs.  A user never calls this package directly and never sees a numba typing error.

Kernels are plain loops over time in the QuantEcon style: one ``@njit`` function per step of the
algorithm (``_pi_update``, ``_plant_update``, ``_rls_update``, ``_tau``, ``_window_push``,
``_alarm_update``, ``_isolate_row``) and entry points that loop over samples and, with
``prange``, over independent runs.  Each run's arithmetic is the same whatever the batch, the
number of threads or the chunking, so results are bit-for-bit independent of all three.  The
step-wise objects of the package (:class:`~fdi_repro.ident.rls.RecursiveLeastSquares`,
:class:`~fdi_repro.detect.window.WindowDetector`) call the same step functions through the
``*_rows`` entry points, so the teaching interface and the whole-record engine agree exactly.

The kernels, by concept (one module each):

* :mod:`~fdi_repro._engine.jit`: the decorator of every kernel (``njit``, cached on disk) and
  the array types of their arguments;
* :mod:`~fdi_repro._engine.loop`: the hybrid closed loop (PI law, exact ZOH plant step, the
  whole-record simulation and its noise);
* :mod:`~fdi_repro._engine.rls`: VFF-RLS (the forgetting schedule's phases and laws, the RLS
  update, whole records and step-wise rows);
* :mod:`~fdi_repro._engine.window`: the sliding-window detector (window means, T² of the
  centroid, SPE, the alarm latch) and the projection on the scores;
* :mod:`~fdi_repro._engine.online`: the on-line loop of the paper's scheme, RLS -> window
  detector -> detection fed back to the RLS, built from the steps of ``rls`` and ``window``;
* :mod:`~fdi_repro._engine.isolation`: the per-sample isolation (angles, eq. (12)
  magnitudes, the single-fault decision);
* :mod:`~fdi_repro._engine.sequential`: CUSUMs and alarm episodes of the structured scheme;
* :mod:`~fdi_repro._engine.signatures`: the switched fault responses of the fault signatures.
* :mod:`~fdi_repro._engine.linsolve`: small dense solves and table interpolation of the GLR
  scheme's kernels;
* :mod:`~fdi_repro._engine.selfnorm`: the GLR scheme's self-normalised detection (on-line noise
  levels, capped variance CUSUMs, re-arming) and the monitor of an accepted linear hypothesis;
* :mod:`~fdi_repro._engine.switchfit`: the switched physical fault hypotheses of the GLR scheme
  (state carried over the switch, nuisances profiled), their fits, scans and monitors;
* :mod:`~fdi_repro._engine.oefit`: output-error fits with a free initial condition (the generic
  plant hypothesis and one parameter family in OE form).

Compiled code is cached on disk (``cache=True``): in ``_engine/__pycache__`` when the package
directory is writable, otherwise in numba's user-wide cache or in ``NUMBA_CACHE_DIR`` (see the
README).

Stale machine code
------------------
numba invalidates a cached kernel only when *its own* source file changes: ``online_series``
(``online.py``) compiles ``_rls_update`` (``rls.py``) into its machine code, and would keep the
old one after ``rls.py`` is edited.  So importing this package compares a digest of every
``_engine/*.py`` with the stamp file ``fdi_repro-engine.stamp`` kept beside numba's cache files
(``_engine/__pycache__`` when the package directory is writable; the directory numba uses under
``NUMBA_CACHE_DIR`` when that is set; numba's user-wide cache when it is the one in use) and,
when they differ, deletes the engine's ``*.nbi``/``*.nbc`` files there before any kernel is
loaded, then writes the new stamp.  A directory that is not writable (an installed, read-only
package) is left alone.

Conventions: ``N`` runs (rows), ``K`` samples, ``nx`` plant states, ``m`` ARX parameters, ``a``
retained principal components, ``p`` influence vectors, ``L`` the sliding window, ``S`` segments
of piecewise-constant loop coefficients.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

_HERE = Path(__file__).resolve().parent
#: Name of the stamp file (the digest of the engine's sources) in each cache directory.
STAMP = "fdi-repro-engine.stamp"


def source_digest(folder: Path = _HERE) -> str:
    """SHA-256 of every ``*.py`` of ``folder`` (names and contents, in name order)."""
    h = hashlib.sha256()
    for path in sorted(folder.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def cache_dirs(folder: Path = _HERE) -> list[Path]:
    """The directories in which numba may keep the compiled kernels of ``folder``'s modules.

    numba's locators (``numba.core.caching``), in numba's order: ``NUMBA_CACHE_DIR`` (a
    subdirectory named after the source directory, ``<folder name>_<sha1 of its path>``), the
    in-tree ``__pycache__`` when the package directory is writable, numba's user-wide cache
    otherwise.  The in-tree directory is listed whenever the package directory is writable.
    """
    from numba.core import caching, config

    subpath = caching._CacheLocator.get_suitable_cache_subpath(str(folder / "__init__.py"))
    user_dir = str(getattr(config, "CACHE_DIR", "") or "")  # set from NUMBA_CACHE_DIR
    dirs = []
    if user_dir:
        dirs.append(Path(user_dir) / subpath)
    in_tree = folder / "__pycache__"
    if os.access(in_tree if in_tree.is_dir() else folder, os.W_OK):
        dirs.append(in_tree)
    elif not user_dir:
        from numba.misc.appdirs import AppDirs

        dirs.append(Path(AppDirs(appname="numba", appauthor=False).user_cache_dir) / subpath)
    return dirs


def _guard_cache(folder: Path = _HERE) -> None:
    """Delete the engine's compiled kernels in every cache directory whose stamp is not the
    digest of the current sources, then stamp it (see the module docstring)."""
    digest = source_digest(folder)
    for cache in cache_dirs(folder):
        stamp = cache / STAMP
        try:
            if stamp.read_text() == digest:
                continue
        except OSError:
            pass  # no stamp yet: any cached kernel there predates the guard
        try:
            cache.mkdir(parents=True, exist_ok=True)
            if not os.access(cache, os.W_OK):
                continue
            for path in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
                path.unlink(missing_ok=True)
            fd, tmp = tempfile.mkstemp(dir=cache, prefix=STAMP + ".", suffix=".tmp")
            with os.fdopen(fd, "w") as f:
                f.write(digest)
            os.replace(tmp, stamp)  # atomic: concurrent processes see an old or a new stamp
        except OSError:
            continue  # not writable after all: numba cannot cache there either


_guard_cache()

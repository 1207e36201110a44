"""Issue 7's learned baselines — scikit-learn gradient boosting and logistic regression on the
standardised log half-order amplitudes and rpm — fitted once per training set and kept in a cache.

Fitting them is most of `crankcrack evaluate`'s time (gradient boosting alone ≈ 10 minutes on the
45k file's 31,490 training simulations × 3,601 inputs, on 2 cores), and what comes out depends only
on what they are fitted on, not on the model being scored: every model trained on one file with one
split meets the same baselines. So the cache key is a SHA-256 of exactly that — the inputs and
labels, the estimators' settings, the libraries and the kernels they run — and an entry found
under it is the same fit, its predictions the same bits (a test compares two evaluations' files).

An entry is a pickle (scikit-learn's own way to keep a fitted estimator), written whole or not at
all (simulate.atomic). Loading a pickle runs what it says, so the cache lives in the user's own
cache folder (:func:`default_cache`), never next to data that may come from elsewhere; an entry
that does not load, or holds something else, is fitted again and replaced.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from simulate.atomic import written_whole

# The estimators' settings (part of the cache key). Gradient boosting: scikit-learn's histogram
# trees, fixed seeds; logistic regression: C chosen on validation (docs/classifier.md).
GRADIENT_BOOSTING = {"presence": {"max_iter": 200, "random_state": 0}, "depth": {"max_iter": 200, "random_state": 0},
                     "location": {"max_iter": 100, "random_state": 0}}
LOGISTIC = {"C": 0.05, "max_iter": 3000}
CACHE_VERSION = 1  # bump when what an entry holds changes


@dataclass(frozen=True)
class Baselines:
    """The fitted estimators: presence, depth (cracked only) and web (cracked only)."""

    gradient_boosting: object
    gradient_boosting_depth: object
    gradient_boosting_location: object
    logistic: object
    logistic_location: object


def fit_baselines(features: np.ndarray, cracked: np.ndarray, depth: np.ndarray, web: np.ndarray,
                  say=lambda msg: None) -> Baselines:
    """Fit every baseline on ``features`` (n, f) with labels ``cracked`` (bool), ``depth`` (a/h)
    and ``web`` (index); depth and web are learned on the cracked rows only."""
    from sklearn.ensemble import HistGradientBoostingClassifier, HistGradientBoostingRegressor
    from sklearn.linear_model import LogisticRegression

    say("  fitting gradient boosting …")
    gb = HistGradientBoostingClassifier(**GRADIENT_BOOSTING["presence"]).fit(features, cracked)
    gb_depth = HistGradientBoostingRegressor(**GRADIENT_BOOSTING["depth"]).fit(features[cracked], depth[cracked])
    gb_loc = HistGradientBoostingClassifier(**GRADIENT_BOOSTING["location"]).fit(features[cracked], web[cracked])
    say("  fitting logistic regression …")
    lr = LogisticRegression(**LOGISTIC).fit(features, cracked)
    lr_loc = LogisticRegression(**LOGISTIC).fit(features[cracked], web[cracked])
    return Baselines(gb, gb_depth, gb_loc, lr, lr_loc)


def baseline_key(features: np.ndarray, cracked: np.ndarray, depth: np.ndarray, web: np.ndarray) -> str:
    """SHA-256 of everything a fit depends on: the arrays (dtype, shape, bytes), the settings, the
    libraries (scikit-learn, numpy, scipy: the logistic fit is scipy's L-BFGS) and the kernels their
    BLAS and loops run (simulate/numerics.py: a fit under other kernels rounds otherwise)."""
    import scipy
    import sklearn

    from simulate.numerics import blas_core, numpy_loops

    h = hashlib.sha256()
    h.update(json.dumps({"cache_version": CACHE_VERSION, "gradient_boosting": GRADIENT_BOOSTING, "logistic": LOGISTIC,
                         "sklearn": sklearn.__version__, "numpy": np.__version__, "scipy": scipy.__version__,
                         "blas_core": blas_core(), "numpy_loops": numpy_loops()}, sort_keys=True).encode())
    for a in (features, cracked, depth, web):
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(memoryview(a).cast("B"))
    return h.hexdigest()


def default_cache() -> Path:
    """``$CRANKCRACK_CACHE``, else ``$XDG_CACHE_HOME/crankcrack``, else ``~/.cache/crankcrack``."""
    if os.environ.get("CRANKCRACK_CACHE"):
        return Path(os.environ["CRANKCRACK_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "crankcrack"


def cached_baselines(features, cracked, depth, web, cache: Path | None, say=lambda msg: None) -> Baselines:
    """The baselines fitted on these arrays: read from ``cache`` (a folder; None: no cache) when an
    entry of theirs is there, else fitted and, with a cache, kept there."""
    if cache is None:
        return fit_baselines(features, cracked, depth, web, say)
    key = baseline_key(features, cracked, depth, web)
    entry = Path(cache) / "baselines" / f"{key}.pickle"
    if entry.is_file():
        try:
            with open(entry, "rb") as f:
                found = pickle.load(f)
            if isinstance(found, Baselines):
                say(f"  baselines read from the cache ({entry}; the same inputs, labels and settings)")
                return found
            say(f"  {entry}: not a baselines entry; fitting them again")
        except Exception as err:  # truncated, another library's pickle, a class that moved: refit
            say(f"  {entry}: unreadable ({type(err).__name__}); fitting the baselines again")
    fitted = fit_baselines(features, cracked, depth, web, say)
    try:
        entry.parent.mkdir(parents=True, exist_ok=True)
        with written_whole(entry) as tmp, open(tmp, "wb") as f:
            pickle.dump(fitted, f, protocol=pickle.HIGHEST_PROTOCOL)
        say(f"  baselines kept in {entry} for the next evaluation on these training simulations")
    except OSError as err:  # a read-only or full cache costs the next run its time, nothing else
        say(f"  baselines not cached ({entry.parent}: {err.strerror or err})")
    return fitted

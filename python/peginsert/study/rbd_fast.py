"""First-order Sobol' indices by RBD-FAST with bootstrap intervals: SALib's
``SALib.analyze.rbd_fast.analyze``, its ``S1`` and ``S1_conf`` to the bit, with the bootstrap's
periodograms taken in one batched call per quantity instead of one call per resample.

SALib defines the method and supplies its parts (the reordering of the rows by an input, the
bias correction, the generator's handling); what is batched is only the periodogram, which
``scipy.signal.periodogram`` computes row by row along the last axis with the same FFT of each
row. SALib's loop makes ``resamples`` calls per quantity, each with a fixed cost of about 1.4 ms
of setting up a short-time FFT (2,020 calls for the default study's two outputs: about 3 s); the
batched call makes one. ``tests/test_study_contributors.py`` checks the two against each other.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import stats  # type: ignore[import-untyped, unused-ignore]

__all__ = ["first_order_indices"]


def first_order_indices(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    *,
    harmonics: int,
    resamples: int,
    confidence: float,
    seed: Any,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """RBD-FAST first-order indices of ``y`` (N,) on each column of ``x`` (N, d), and their
    bootstrap half-widths, as ``SALib.analyze.rbd_fast.analyze(problem, x, y, M=harmonics,
    num_resamples=resamples, conf_level=confidence, seed=seed)`` gives them (``S1``, ``S1_conf``;
    each shape (d,)); ``seed`` as SALib takes it (an int, or a generator it spawns from). Needs
    SALib."""
    from SALib.analyze.rbd_fast import permute_outputs, unskew_S1  # type: ignore[import-untyped, unused-ignore]
    from SALib.util import handle_seed  # type: ignore[import-untyped, unused-ignore]

    rng = handle_seed(seed)
    n, d = x.shape
    half = int(n * 0.5)
    z = stats.norm.ppf(0.5 + confidence / 2.0)
    s1 = np.empty(d)
    conf = np.empty(d)
    for i in range(d):
        column = x[:, i]
        s1[i] = unskew_S1(_first_order(permute_outputs(column, y)[None, :], harmonics)[0], harmonics, n)
        # SALib's bootstrap draws, in its order: one index sample of half the rows per resample.
        idx = np.stack([rng.choice(n, replace=True, size=half) for _ in range(resamples)])
        permuted = _permuted_rows(column[idx], y[idx])
        boot = unskew_S1(_first_order(permuted, harmonics), harmonics, half)
        conf[i] = z * boot.std(ddof=1)
    return s1, conf


def _permuted_rows(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
    """SALib's ``permute_outputs`` of each row of ``x``, ``y`` (R, N): ``y`` read in the order of
    ``x``, the even ranks up and the odd ones back down (the same sort of each row as SALib's
    one-dimensional call)."""
    order = np.argsort(x, axis=1)
    order = np.concatenate([order[:, ::2], order[:, 1::2][:, ::-1]], axis=1)
    return np.asarray(np.take_along_axis(y, order, axis=1), dtype=np.float64)


def _first_order(permuted: NDArray[np.float64], harmonics: int) -> NDArray[np.float64]:
    """SALib's ``compute_first_order`` of each row of ``permuted`` (R, N): the power of the first
    ``harmonics`` harmonics over the power of all but the mean."""
    from scipy.signal import periodogram  # type: ignore[import-untyped, unused-ignore]

    _, pxx = periodogram(permuted, axis=-1)
    return np.asarray(np.sum(pxx[:, 1 : harmonics + 1], axis=1) / np.sum(pxx[:, 1:], axis=1), dtype=np.float64)

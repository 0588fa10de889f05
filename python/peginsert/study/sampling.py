"""Samplers: the inputs of sample ``i`` of a study, derived from the root seed and ``i`` alone.

Every sampler computes the rows for indices ``[start, stop)`` of a study of ``n`` samples
without reference to any other chunk, so a study gives the same rows whatever its chunking, its
executor or its worker count, and a resumed study continues exactly where it stopped.

- ``"sobol"``: scrambled Sobol' points (``scipy.stats.qmc.Sobol``, LMS + digital shift, the
  scrambling drawn from a generator keyed by the seed); row ``i`` is point ``i`` of the sequence,
  reached with ``fast_forward(i)``. The balance properties hold for the whole study when ``n``
  is a power of 2 (and for every aligned block of ``2**k`` rows).
- ``"random"``: independent uniforms from a counter-based generator: numpy's ``Philox`` keyed by
  (seed, quantity) and advanced to counter ``i``, one 4-word block per sample and quantity.
- ``"lhs"``: Latin hypercube over the ``n`` samples: in each dimension, sample ``i`` lies in
  stratum ``pi(i)`` of ``n`` equal strata, ``pi`` a pseudo-random permutation of ``range(n)``
  keyed by (seed, quantity, n) and computed per index (a keyed Feistel bijection with cycle
  walking), jittered inside the stratum by the counter-based generator.

The uniforms are mapped to each quantity's distribution by its inverse CDF
(:meth:`~peginsert.study.tolerances.Tolerance.ppf`); a fixed quantity gives a constant column.

Randomness an evaluator adds of its own (the wrist sensor's noise) is keyed per row by
:func:`case_keys`, from the root seed and the row's index alone, like the inputs.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import NDArray
from scipy.stats import qmc  # type: ignore[import-untyped, unused-ignore]

from peginsert.errors import ParameterError
from peginsert.study.tolerances import ToleranceSpec

__all__ = [
    "MAX_SAMPLES",
    "SAMPLERS",
    "Sampler",
    "check_sampler",
    "case_keys",
    "check_seed",
    "derived_generator",
    "input_keys",
    "inputs_of_uniforms",
    "sample_inputs",
    "sample_uniforms",
]

Sampler = Literal["sobol", "lhs", "random"]
#: The sampler names.
SAMPLERS: tuple[str, ...] = ("sobol", "lhs", "random")

#: Largest study: 2**30 for Sobol' (the 30-bit sequence's length), 2**40 otherwise.
MAX_SAMPLES: dict[str, int] = {"sobol": 2**30, "lhs": 2**40, "random": 2**40}

_SOBOL_BITS = 30
_FEISTEL_ROUNDS = 8
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def check_sampler(sampler: Any) -> Sampler:
    """``sampler`` if it is a sampler name; else :class:`~peginsert.ParameterError`."""
    if sampler not in SAMPLERS:
        raise ParameterError("sampler", sampler, f"one of {', '.join(SAMPLERS)}")
    return cast(Sampler, sampler)


def check_seed(seed: Any) -> int:
    """``seed`` if it is an integer >= 0; else :class:`~peginsert.ParameterError`."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError("seed", seed, "an integer >= 0")
    return int(seed)


def _check_range(sampler: str, n: Any, start: Any, stop: Any) -> tuple[int, int, int]:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= MAX_SAMPLES[sampler]:
        raise ParameterError("n", n, f"an integer in [1, {MAX_SAMPLES[sampler]}] for the {sampler} sampler")
    for name, v in (("start", start), ("stop", stop)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ParameterError(name, v, "an integer")
    if not 0 <= start <= stop <= n:
        raise ParameterError("start, stop", (start, stop), f"0 <= start <= stop <= n = {n}")
    return int(n), int(start), int(stop)


def _words(count: int, *parts: object) -> NDArray[np.uint64]:
    """``count`` 64-bit words derived from the parts (domain-separated, stable everywhere)."""
    text = "peginsert.study.sampling/v1/" + "/".join(str(p) for p in parts)
    digest = hashlib.shake_256(text.encode("utf-8")).digest(8 * count)
    return np.frombuffer(digest, dtype="<u8").astype(np.uint64)


def derived_generator(seed: int, *purpose: object) -> np.random.Generator:
    """A numpy Generator seeded from the root seed and a purpose (domain separation): the same
    in every process for the same arguments, independent of the samplers' streams."""
    entropy = [int(w) for w in _words(4, check_seed(seed), "generator", *purpose)]
    return np.random.default_rng(np.random.SeedSequence(entropy))


def _philox_uniforms(key: NDArray[np.uint64], start: int, stop: int, bits: int = 52) -> NDArray[np.float64]:
    """Uniforms for counters ``start..stop-1`` of a Philox stream: one per counter (the first of
    its four words), ``(k + 0.5) / 2**bits`` with ``k`` the word's top ``bits`` bits, so in
    ``[2**-(bits+1), 1 - 2**-(bits+1)]`` and never 0 or 1."""
    gen = np.random.Philox(key=key)
    gen.advance(start)
    raw = gen.random_raw(4 * (stop - start)).reshape(-1, 4)[:, 0]
    return ((raw >> np.uint64(64 - bits)).astype(np.float64) + 0.5) * 2.0**-bits


def _mix64(z: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """The splitmix64 finaliser (a bijective 64-bit mixer), elementwise."""
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


def _permute(x: NDArray[np.uint64], n: int, round_keys: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """A keyed pseudo-random permutation of ``range(n)`` applied to ``x`` (values < n):
    a balanced Feistel network on the smallest even number of bits covering ``n``, with
    cycle walking back into ``range(n)``."""
    bits = max(2, (n - 1).bit_length())
    bits += bits % 2
    half = np.uint64(bits // 2)
    mask = np.uint64((1 << (bits // 2)) - 1)

    def encrypt(v: NDArray[np.uint64]) -> NDArray[np.uint64]:
        left: NDArray[np.uint64] = v >> half
        right: NDArray[np.uint64] = v & mask
        for k in round_keys:
            left, right = right, left ^ (_mix64(right ^ k) & mask)
        return (left << half) | right

    y = encrypt(x)
    todo = np.flatnonzero(y >= np.uint64(n))
    while todo.size:
        y[todo] = encrypt(y[todo])
        todo = todo[y[todo] >= np.uint64(n)]
    return y


def case_keys(seed: int, start: int, stop: int) -> NDArray[np.uint64]:
    """The keys of rows ``start..stop-1`` of a study with root seed ``seed``: uint64, shape
    ``(stop - start,)``, the splitmix64 mix of a seed-derived word plus the row index. An
    evaluator derives any randomness of its own (sensor noise) from its rows' keys, so that a row
    gives the same result whatever its chunk, worker or executor."""
    seed = check_seed(seed)
    base = _words(1, seed, "case-key")[0]
    with np.errstate(over="ignore"):
        return _mix64(base + np.arange(start, stop, dtype=np.uint64))


def input_keys(inputs: Mapping[str, NDArray[np.float64]]) -> NDArray[np.uint64]:
    """Keys derived from the rows' input values themselves (uint64, one per row): for
    evaluations that are not rows of a study (the worst-case search, a replay), so that the same
    inputs always give the same noise."""
    names = sorted(inputs)
    n = len(next(iter(inputs.values()))) if names else 0
    key = np.full(n, _words(1, "input-key")[0], dtype=np.uint64)
    with np.errstate(over="ignore"):
        for name in names:
            bits = np.ascontiguousarray(inputs[name], dtype=np.float64).view(np.uint64)
            key = _mix64(key ^ bits ^ _words(1, "input-key", name)[0])
    return key


def _sobol(names: Sequence[str], seed: int, start: int, stop: int) -> NDArray[np.float64]:
    d = len(names)
    rng = derived_generator(seed, "sobol", ",".join(names))
    try:
        engine = qmc.Sobol(d, scramble=True, bits=_SOBOL_BITS, rng=rng)
    except TypeError:  # pragma: no cover - scipy < 1.15 has no ``rng`` keyword
        engine = qmc.Sobol(d, scramble=True, bits=_SOBOL_BITS, seed=rng)
    m = stop - start
    if start > 0:
        engine.fast_forward(start)
        points = engine.random(m)
    else:
        # Drawing the first point alone keeps scipy from warning that a first draw of a
        # non-power-of-2 count breaks the balance (it does not: every row is index-derived).
        first = engine.random(1)
        points = np.vstack([first, engine.random(m - 1)]) if m > 1 else first
    # Points are k / 2**30: centre each in its cell, off 0 (which an inverse CDF maps to -inf).
    return np.asarray(points, dtype=np.float64) + 2.0 ** -(_SOBOL_BITS + 1)


def _lhs(names: Sequence[str], seed: int, n: int, start: int, stop: int) -> NDArray[np.float64]:
    # Jitter with few enough bits that stratum + jitter is exact and (stratum + jitter) / n
    # stays strictly inside its stratum after rounding.
    jitter_bits = min(52, 49 - n.bit_length())
    index = np.arange(start, stop, dtype=np.uint64)
    out = np.empty((stop - start, len(names)), dtype=np.float64)
    for j, name in enumerate(names):
        stratum = _permute(index, n, _words(_FEISTEL_ROUNDS, seed, "lhs-permutation", name, n))
        jitter = _philox_uniforms(_words(2, seed, "lhs-jitter", name), start, stop, jitter_bits)
        out[:, j] = (stratum.astype(np.float64) + jitter) / n
    return out


def _random(names: Sequence[str], seed: int, start: int, stop: int) -> NDArray[np.float64]:
    out = np.empty((stop - start, len(names)), dtype=np.float64)
    for j, name in enumerate(names):
        out[:, j] = _philox_uniforms(_words(2, seed, "random", name), start, stop)
    return out


def sample_uniforms(
    names: Sequence[str], *, sampler: Sampler, seed: int, n: int, start: int, stop: int
) -> NDArray[np.float64]:
    """Uniforms in (0, 1) for samples ``start..stop-1`` of a study of ``n``.

    Parameters
    ----------
    names : sequence of str
        The dimensions (varied quantities), in canonical order.
    sampler : {"sobol", "lhs", "random"}
        See the module docstring.
    seed : int
        Root seed, >= 0.
    n : int
        Total number of samples of the study (LHS strata depend on it; the other samplers do
        not, but it bounds ``stop``).
    start, stop : int
        The index range, ``0 <= start <= stop <= n``.

    Returns
    -------
    ndarray, shape (stop - start, len(names))
        Row ``k`` depends only on (sampler, seed, names, n, ``start + k``).
    """
    sampler = check_sampler(sampler)
    seed = check_seed(seed)
    n, start, stop = _check_range(sampler, n, start, stop)
    if not names or stop == start:
        return np.empty((stop - start, len(names)), dtype=np.float64)
    if sampler == "sobol":
        return _sobol(names, seed, start, stop)
    if sampler == "lhs":
        return _lhs(names, seed, n, start, stop)
    return _random(names, seed, start, stop)


def sample_inputs(
    spec: ToleranceSpec, *, sampler: Sampler, seed: int, n: int, start: int, stop: int
) -> dict[str, NDArray[np.float64]]:
    """The evaluator inputs for samples ``start..stop-1`` of a study of ``n``.

    Returns
    -------
    dict
        One float64 array of shape ``(stop - start,)`` per quantity of ``spec`` (canonical
        order): the varied ones from :func:`sample_uniforms` through their inverse CDF, the
        fixed ones constant.
    """
    u = sample_uniforms(spec.varied, sampler=sampler, seed=seed, n=n, start=start, stop=stop)
    return inputs_of_uniforms(spec, u)


def inputs_of_uniforms(spec: ToleranceSpec, u: NDArray[np.float64]) -> dict[str, NDArray[np.float64]]:
    """The evaluator inputs of parts at uniforms ``u`` (shape (m, len(spec.varied)), columns in
    ``spec.varied`` order): one float64 array of shape (m,) per quantity of ``spec`` (canonical
    order), each varied one through its inverse CDF, the fixed ones constant."""
    m = u.shape[0]
    out: dict[str, NDArray[np.float64]] = {}
    j = 0
    for t in spec:
        if t.varied:
            out[t.name] = t.ppf(u[:, j])
            j += 1
        else:
            out[t.name] = t.ppf(np.full(m, 0.5))
    return out

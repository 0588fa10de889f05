"""Samplers: rows derived from (seed, index) only; stratification; distributions."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats
from study_double import example_spec

from peginsert import ParameterError
from peginsert.study import SAMPLERS, Tolerance, ToleranceSpec, sample_inputs, sample_uniforms

NAMES = ("dx", "dy", "dyaw", "friction")


def _chunked(sampler: str, n: int, bounds: list[int], seed: int = 11) -> np.ndarray:
    parts = [
        sample_uniforms(NAMES, sampler=sampler, seed=seed, n=n, start=a, stop=b)  # type: ignore[arg-type]
        for a, b in itertools.pairwise(bounds)
    ]
    return np.vstack(parts)


@pytest.mark.parametrize("sampler", SAMPLERS)
@settings(max_examples=15, deadline=None)
@given(data=st.data())
def test_rows_do_not_depend_on_chunking(sampler: str, data: st.DataObject) -> None:
    n = data.draw(st.integers(1, 600), label="n")
    cuts = sorted(set(data.draw(st.lists(st.integers(0, n), max_size=8), label="cuts")) | {0, n})
    whole = _chunked(sampler, n, [0, n])
    parts = _chunked(sampler, n, cuts)
    assert whole.shape == (n, len(NAMES))
    assert np.array_equal(whole.view(np.uint64), parts.view(np.uint64))
    assert np.all((whole > 0) & (whole < 1))


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_single_rows_equal_the_block(sampler: str) -> None:
    n = 64
    whole = _chunked(sampler, n, [0, n])
    for i in (0, 1, 31, 63):
        row = _chunked(sampler, n, [i, i + 1])
        assert np.array_equal(row[0].view(np.uint64), whole[i].view(np.uint64))


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_seed_changes_the_rows(sampler: str) -> None:
    a = _chunked(sampler, 100, [0, 100], seed=1)
    b = _chunked(sampler, 100, [0, 100], seed=2)
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("n", [1, 2, 3, 7, 100, 1000, 4099])
def test_lhs_one_point_per_stratum_in_each_dimension(n: int) -> None:
    u = _chunked("lhs", n, sorted({0, n // 3, n // 2, n}))
    strata = np.floor(u * n).astype(np.int64)
    for j in range(u.shape[1]):
        assert np.array_equal(np.sort(strata[:, j]), np.arange(n)), j
    # The permutations differ between dimensions.
    if n >= 100:
        assert not np.array_equal(strata[:, 0], strata[:, 1])


@pytest.mark.parametrize("m", [0, 1, 4, 10])
def test_sobol_power_of_two_marginals_are_stratified(m: int) -> None:
    n = 2**m
    u = _chunked("sobol", n, sorted({0, n // 2, n}))
    strata = np.floor(u * n).astype(np.int64)
    for j in range(u.shape[1]):
        assert np.array_equal(np.sort(strata[:, j]), np.arange(n))
    # Every aligned block of 2**k rows is balanced too (digital net property).
    if m >= 4:
        k = m - 2
        block = u[2**k : 2 * 2**k]
        assert np.array_equal(np.sort(np.floor(block[:, 0] * 2**k)), np.arange(2**k))


def test_sobol_emits_no_balance_warning() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sample_uniforms(NAMES, sampler="sobol", seed=0, n=1000, start=0, stop=37)
        sample_uniforms(NAMES, sampler="sobol", seed=0, n=1000, start=37, stop=1000)


@pytest.mark.parametrize("sampler", ["random", "lhs"])
def test_counter_based_columns_are_keyed_by_quantity(sampler: str) -> None:
    a = sample_uniforms(("dx", "dy"), sampler=sampler, seed=5, n=50, start=0, stop=50)  # type: ignore[arg-type]
    b = sample_uniforms(("dx", "friction"), sampler=sampler, seed=5, n=50, start=0, stop=50)  # type: ignore[arg-type]
    assert np.array_equal(a[:, 0], b[:, 0])
    assert not np.array_equal(a[:, 1], b[:, 1])


def test_random_uniforms_look_uniform() -> None:
    u = sample_uniforms(("dx",), sampler="random", seed=3, n=20000, start=0, stop=20000)[:, 0]
    assert stats.kstest(u, "uniform").pvalue > 1e-3


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_distributions_respect_bounds_and_moments(sampler: str) -> None:
    spec = ToleranceSpec(
        (
            Tolerance.normal("dx", 1e-4, 2e-4),
            Tolerance.normal("dy", 0.0, 2e-4, bounds=(-1e-4, 5e-4)),
            Tolerance.uniform("dyaw", -0.02, 0.01),
            Tolerance.fixed("friction", 0.3),
        )
    )
    n = 4096
    x = sample_inputs(spec, sampler=sampler, seed=9, n=n, start=0, stop=n)  # type: ignore[arg-type]
    assert list(x) == ["dx", "dy", "dyaw", "friction"]
    assert all(v.dtype == np.float64 and v.shape == (n,) for v in x.values())
    # Fixed: a constant column.
    assert np.all(x["friction"] == 0.3)
    # Uniform: inside the bounds, mean at the midpoint.
    assert x["dyaw"].min() >= -0.02 and x["dyaw"].max() <= 0.01
    assert abs(x["dyaw"].mean() - (-0.005)) < 0.03 * 0.03
    # Truncated normal: inside the bounds, mean and sigma those of scipy's truncnorm.
    a, b = (-1e-4 - 0.0) / 2e-4, (5e-4 - 0.0) / 2e-4
    mean, var = stats.truncnorm.stats(a, b, loc=0.0, scale=2e-4, moments="mv")
    assert x["dy"].min() >= -1e-4 and x["dy"].max() <= 5e-4
    assert abs(x["dy"].mean() - mean) < 0.05 * np.sqrt(var)
    assert abs(x["dy"].std() / np.sqrt(var) - 1) < 0.05
    # Unbounded normal: mean and sigma.
    assert abs(x["dx"].mean() - 1e-4) < 0.05 * 2e-4
    assert abs(x["dx"].std() / 2e-4 - 1) < 0.05
    assert np.all(np.isfinite(x["dx"]))


def test_every_quantity_of_example_spec_in_range() -> None:
    spec = example_spec()
    x = sample_inputs(spec, sampler="random", seed=0, n=20000, start=0, stop=20000)
    for t in spec:
        if t.bounds is not None:
            assert x[t.name].min() >= t.bounds[0] and x[t.name].max() <= t.bounds[1]


def test_argument_errors() -> None:
    with pytest.raises(ParameterError) as info:
        sample_uniforms(NAMES, sampler="halton", seed=0, n=10, start=0, stop=10)  # type: ignore[arg-type]
    assert info.value.field == "sampler"
    with pytest.raises(ParameterError) as info:
        sample_uniforms(NAMES, sampler="sobol", seed=-1, n=10, start=0, stop=10)
    assert info.value.field == "seed"
    with pytest.raises(ParameterError):
        sample_uniforms(NAMES, sampler="lhs", seed=0, n=10, start=5, stop=11)
    with pytest.raises(ParameterError) as info:
        sample_uniforms(NAMES, sampler="sobol", seed=0, n=2**30 + 1, start=0, stop=1)
    assert info.value.field == "n"

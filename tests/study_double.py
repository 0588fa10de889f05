"""TEST DOUBLE for the study infrastructure: a closed-form stand-in for the physics evaluator.

Nothing here is physics. ``ClosedFormEvaluator`` only has the shape of the real evaluator
(the :class:`peginsert.study.Evaluator` protocol): picklable plain configuration, elementwise
and deterministic, with a capture test, a smooth fake peak force and statuses derived from
them. Also helpers shared by the ``tests/test_study_*.py`` files.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from peginsert.study import STUDY_STATUSES, Tolerance, ToleranceSpec

#: Nominal scenario of the double (SI units): a 10 mm peg in a 10.04 mm hole, both chamfered.
NOMINAL: dict[str, float] = {
    "dx": 0.0,
    "dy": 0.0,
    "dyaw": 0.0,
    "peg_width": 0.010,
    "peg_chamfer_width": 0.0005,
    "peg_chamfer_angle": math.radians(45.0),
    "hole_width": 0.01004,
    "hole_chamfer_width": 0.0005,
    "hole_chamfer_angle": math.radians(45.0),
    "friction": 0.2,
    "servo_stiffness_scale": 1.0,
    "servo_damping_scale": 1.0,
}

INSERTED, NOT_CAPTURED, OVER_FORCE_LIMIT, DIVERGED = (STUDY_STATUSES.index(s) for s in STUDY_STATUSES[:4])


@dataclass(frozen=True)
class ClosedFormEvaluator:
    """Closed-form test double.

    - captured when ``(peg_width - 2 peg_chamfer_width) k(dyaw) + 2 max(|dx|, |dy|) <=
      hole_width + 2 hole_chamfer_width``, ``k = cos|dyaw| + sin|dyaw|``;
    - a smooth fake peak force growing with the lateral misalignment, the servo stiffness and
      the friction, with a bump in friction around 0.25 (so the worst case is not at a corner);
    - status: ``diverged`` when ``servo_damping_scale < diverge_below`` (force and time NaN),
      else ``not_captured``, else ``over_force_limit`` when the force exceeds the limit, else
      ``inserted``.

    ``delay_s`` sleeps in every call, to make a run slow enough to kill; it is not part of
    :meth:`config`, so a slowed run and a fast one are the same study.
    """

    force_limit_n: float = 60.0
    stiffness_n_per_m: float = 6.0e4
    diverge_below: float = 0.3
    delay_s: float = field(default=0.0, compare=False)

    def config(self) -> dict[str, Any]:
        return {
            "force_limit_n": self.force_limit_n,
            "stiffness_n_per_m": self.stiffness_n_per_m,
            "diverge_below": self.diverge_below,
        }

    def evaluate(self, inputs: Mapping[str, NDArray[np.float64]], case_keys: Any = None) -> dict[str, NDArray[Any]]:
        if self.delay_s:
            time.sleep(self.delay_s)
        sizes = {np.asarray(v).shape for v in inputs.values()}
        assert len(sizes) == 1, sizes
        (shape,) = sizes
        unknown = set(inputs) - set(NOMINAL)
        assert not unknown, unknown
        q = {
            k: np.asarray(inputs[k], dtype=np.float64) if k in inputs else np.full(shape, v) for k, v in NOMINAL.items()
        }
        psi = np.abs(q["dyaw"])
        k = np.cos(psi) + np.sin(psi)
        d_inf = np.maximum(np.abs(q["dx"]), np.abs(q["dy"]))
        tip = q["peg_width"] - 2.0 * q["peg_chamfer_width"]
        mouth = q["hole_width"] + 2.0 * q["hole_chamfer_width"]
        captured = tip * k + 2.0 * d_inf <= mouth
        lateral = np.sqrt(q["dx"] ** 2 + q["dy"] ** 2 + 1e-12) + 0.5 * q["peg_width"] * (k - 1.0)
        mu = q["friction"]
        bump = 1.0 + 0.6 * np.exp(-(((mu - 0.25) / 0.05) ** 2))
        force = (
            5.0
            + self.stiffness_n_per_m
            * q["servo_stiffness_scale"]
            * lateral
            * (1.0 + mu)
            * bump
            / np.sin(q["peg_chamfer_angle"])
            + 2.0 * q["servo_damping_scale"]
        )
        cycle = 0.8 + 2.0e2 * lateral / q["servo_stiffness_scale"] + 0.1 * mu
        diverged = q["servo_damping_scale"] < self.diverge_below
        status = np.where(
            diverged,
            DIVERGED,
            np.where(~captured, NOT_CAPTURED, np.where(force > self.force_limit_n, OVER_FORCE_LIMIT, INSERTED)),
        ).astype(np.int8)
        force = np.where(diverged, np.nan, force)
        cycle = np.where(diverged, np.nan, cycle)
        return {"status": status, "captured": captured, "peak_force_n": force, "cycle_time_s": cycle}


class RecordingEvaluator:
    """Wraps an evaluator and records every input row and force it was asked for (not
    picklable state worth shipping: for in-process tests)."""

    def __init__(self, inner: ClosedFormEvaluator) -> None:
        self.inner = inner
        self.calls: list[dict[str, NDArray[np.float64]]] = []
        self.forces: list[NDArray[np.float64]] = []

    def config(self) -> dict[str, Any]:
        return self.inner.config()

    def evaluate(self, inputs: Mapping[str, NDArray[np.float64]], case_keys: Any = None) -> dict[str, NDArray[Any]]:
        out = self.inner.evaluate(inputs, case_keys)
        self.calls.append({k: np.array(v, copy=True) for k, v in inputs.items()})
        self.forces.append(np.asarray(out["peak_force_n"], dtype=np.float64))
        return out

    def rows(self) -> dict[str, NDArray[np.float64]]:
        keys = self.calls[0].keys()
        return {k: np.concatenate([c[k] for c in self.calls]) for k in keys}

    def max_force(self) -> float:
        f = np.concatenate(self.forces)
        return float(np.max(f[np.isfinite(f)]))


def example_spec() -> ToleranceSpec:
    """A specification varying misalignment, geometry, friction and servo damping."""
    return ToleranceSpec(
        (
            Tolerance.normal("dx", 0.0, 2.0e-4),
            Tolerance.normal("dy", 0.0, 2.0e-4, bounds=(-6.0e-4, 6.0e-4)),
            Tolerance.uniform("dyaw", -0.02, 0.02),
            Tolerance.normal("peg_width", 0.010, 5.0e-6, bounds=(0.00998, 0.01002)),
            Tolerance.fixed("hole_width", 0.01004),
            Tolerance.uniform("friction", 0.1, 0.4),
            Tolerance.uniform("servo_damping_scale", 0.25, 1.5),
        )
    )


def assert_tables_identical(a: pa.Table, b: pa.Table) -> None:
    """Same schema, same rows, every float bit for bit (NaN included)."""
    assert a.schema.equals(b.schema, check_metadata=False), (a.schema, b.schema)
    assert a.num_rows == b.num_rows
    for name in a.column_names:
        x, y = a.column(name), b.column(name)
        if pa.types.is_floating(x.type):
            xa, ya = x.to_numpy(), y.to_numpy()
            assert np.array_equal(xa.view(np.uint64), ya.view(np.uint64)), name
        else:
            assert x.to_pylist() == y.to_pylist(), name


#: The weighted double's quantities: name -> (lower, upper, weight on the fake force in N).
WEIGHTS: dict[str, tuple[float, float, float]] = {
    "dx": (-1.0e-4, 1.0e-4, 30.0),
    "dy": (-1.0e-4, 1.0e-4, 15.0),
    "friction": (0.1, 0.3, 5.0),
    "servo_damping_scale": (0.8, 1.2, 0.0),  # no effect
}


@dataclass(frozen=True)
class WeightedEvaluator:
    """TEST DOUBLE with known contributors: every quantity of :data:`WEIGHTS` uniform, the fake
    peak force ``base + sum_i w_i u_i`` with ``u_i`` the quantity scaled to [-1, 1], and the
    status ``over_force_limit`` above ``limit_n``, else ``inserted`` (always captured). Its
    first-order shares are known in closed form (force: ``w_i^2 / sum w^2``)."""

    base_n: float = 50.0
    limit_n: float = 70.0

    def config(self) -> dict[str, Any]:
        return {"weighted_double": True, "base_n": self.base_n, "limit_n": self.limit_n}

    def evaluate(self, inputs: Mapping[str, NDArray[np.float64]], case_keys: Any = None) -> dict[str, NDArray[Any]]:
        (n,) = {np.asarray(v).shape[0] for v in inputs.values()}
        force = np.full(n, self.base_n)
        for name, (lo, hi, w) in WEIGHTS.items():
            u = (np.asarray(inputs[name]) - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
            force = force + w * u
        status = np.where(force > self.limit_n, OVER_FORCE_LIMIT, INSERTED).astype(np.int8)
        return {
            "status": status,
            "captured": np.ones(n, dtype=bool),
            "peak_force_n": force,
            "cycle_time_s": np.full(n, 0.5),
        }


def weighted_spec() -> ToleranceSpec:
    """The weighted double's specification: every quantity of :data:`WEIGHTS` uniform on its range."""
    return ToleranceSpec(tuple(Tolerance.uniform(k, lo, hi) for k, (lo, hi, _) in WEIGHTS.items()))

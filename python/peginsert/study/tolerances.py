"""The tolerance specification: per sampled quantity, its distribution.

In TOML (every key optional but ``distribution``; a bare number is shorthand for ``fixed``)::

    [tolerances]
    dx = { distribution = "normal", mean = 0.0, sigma = 2e-4 }
    dy = { distribution = "normal", mean = 0.0, sigma = 2e-4, bounds = [-5e-4, 5e-4] }
    dyaw = { distribution = "uniform", bounds = [-0.01, 0.01] }
    contact_stiffness = { distribution = "loguniform", bounds = [5e6, 2e7] }
    friction = { distribution = "fixed", value = 0.3 }

Quantities not listed keep the evaluator's nominal scenario: a specification lists only what
is varied or explicitly fixed. Names, units and ranges are those of
:data:`~peginsert.study.quantities.QUANTITIES`.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass
from os import PathLike
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import special, stats  # type: ignore[import-untyped, unused-ignore]

from peginsert._toml import read_toml
from peginsert.errors import ConfigError, ParameterError
from peginsert.files import write_text_atomic
from peginsert.study._hashing import canonical_json, sha256_hex
from peginsert.study.quantities import QUANTITIES

__all__ = [
    "DISTRIBUTIONS",
    "NORMAL_SEARCH_SIGMAS",
    "Distribution",
    "Tolerance",
    "ToleranceSpec",
    "check_spec_not_empty",
]

Distribution = Literal["normal", "uniform", "loguniform", "fixed"]
#: The distributions a tolerance may have.
DISTRIBUTIONS: tuple[str, ...] = ("normal", "uniform", "loguniform", "fixed")

#: Half-width, in sigmas, of the box an unbounded normal tolerance contributes to the corner
#: enumeration and the worst-case optimiser.
NORMAL_SEARCH_SIGMAS = 4.0

#: The samplers' uniforms lie in [2**-53, 1 - 2**-53], so an unbounded normal never leaves
#: mean +- Z_MAX sigma (about 8.21 sigma): that interval must lie inside the quantity's range.
Z_MAX = float(special.ndtri(1.0 - 2.0**-53))
_U_MIN = 2.0**-53
_U_MAX = 1.0 - 2.0**-53

_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    # distribution: (required keys, optional keys), besides "distribution"
    "normal": (("mean", "sigma"), ("bounds",)),
    "uniform": (("bounds",), ()),
    "loguniform": (("bounds",), ()),
    "fixed": (("value",), ()),
}


@dataclass(frozen=True)
class Tolerance:
    """The distribution of one quantity; immutable. Build one with :meth:`normal`,
    :meth:`uniform` or :meth:`fixed`.

    Attributes
    ----------
    name : str
        The quantity (a key of :data:`~peginsert.study.quantities.QUANTITIES`).
    distribution : {"normal", "uniform", "loguniform", "fixed"}
        ``"normal"`` with ``bounds`` is the normal truncated to them; ``"loguniform"`` is uniform
        in the logarithm between positive bounds (for a quantity known only to within a factor,
        such as the contact stiffness), like ``scipy.stats.loguniform``.
    mean, sigma : float or None
        Normal only: mean and standard deviation of the (untruncated) normal, in the quantity's unit.
    bounds : (float, float) or None
        ``(lower, upper)``, required for uniform and loguniform (``0 < lower``), optional for
        normal (truncation).
    value : float or None
        Fixed only: the value.

    Invalid values raise :class:`~peginsert.ParameterError` naming the key
    (``"tolerances.dx.sigma"``).
    """

    name: str
    distribution: Distribution
    mean: float | None = None
    sigma: float | None = None
    bounds: tuple[float, float] | None = None
    value: float | None = None

    @classmethod
    def normal(cls, name: str, mean: float, sigma: float, bounds: tuple[float, float] | None = None) -> Tolerance:
        """Normal with ``mean`` and ``sigma``, truncated to ``bounds`` when given."""
        return cls(name, "normal", mean=mean, sigma=sigma, bounds=bounds)

    @classmethod
    def uniform(cls, name: str, lower: float, upper: float) -> Tolerance:
        """Uniform on ``[lower, upper]``."""
        return cls(name, "uniform", bounds=(lower, upper))

    @classmethod
    def loguniform(cls, name: str, lower: float, upper: float) -> Tolerance:
        """Log-uniform on ``[lower, upper]``, ``0 < lower < upper``: ``log x`` is uniform."""
        return cls(name, "loguniform", bounds=(lower, upper))

    @classmethod
    def fixed(cls, name: str, value: float) -> Tolerance:
        """Always ``value``."""
        return cls(name, "fixed", value=value)

    def __post_init__(self) -> None:
        field = f"tolerances.{self.name}"
        if not isinstance(self.name, str) or self.name not in QUANTITIES:
            raise ConfigError(field, self.name, f"a quantity name, one of {', '.join(QUANTITIES)}")
        q = QUANTITIES[self.name]
        if not isinstance(self.distribution, str) or self.distribution not in _KEYS:
            raise ConfigError(f"{field}.distribution", self.distribution, f"one of {', '.join(DISTRIBUTIONS)}")
        required, optional = _KEYS[self.distribution]
        for key in ("mean", "sigma", "bounds", "value"):
            given = getattr(self, key) is not None
            if key in required and not given:
                raise ConfigError(f"{field}.{key}", None, f"a value (required for a {self.distribution} tolerance)")
            if given and key not in required + optional:
                raise ConfigError(
                    f"{field}.{key}",
                    getattr(self, key),
                    f"no value: a {self.distribution} tolerance takes " + ", ".join(required + optional),
                )
        for key in ("mean", "sigma", "value"):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, _finite(getattr(self, key), f"{field}.{key}"))
        if self.bounds is not None:
            raw = self.bounds
            pair = tuple(raw) if isinstance(raw, Iterable) and not isinstance(raw, (str, bytes)) else ()
            if len(pair) != 2:
                raise ConfigError(f"{field}.bounds", raw, "a pair [lower, upper]")
            lo, hi = _finite(pair[0], f"{field}.bounds[0]"), _finite(pair[1], f"{field}.bounds[1]")
            if not lo < hi:
                raise ParameterError(f"{field}.bounds", (lo, hi), "lower < upper")
            if self.distribution == "loguniform" and not lo > 0:
                raise ParameterError(f"{field}.bounds[0]", lo, "> 0 (a log-uniform tolerance's bounds are positive)")
            q.check(lo, f"{field}.bounds[0]")
            q.check(hi, f"{field}.bounds[1]")
            object.__setattr__(self, "bounds", (lo, hi))
        if self.distribution == "normal":
            mean, sigma = cast(float, self.mean), cast(float, self.sigma)
            if not sigma > 0:
                raise ParameterError(f"{field}.sigma", sigma, f"finite and > 0 ({q.unit})")
            if self.bounds is None:
                q.check(mean, f"{field}.mean")
                for side, x in (("lower", mean - Z_MAX * sigma), ("upper", mean + Z_MAX * sigma)):
                    if not q.contains(x):
                        raise ParameterError(
                            f"{field}.sigma",
                            sigma,
                            f"small enough that mean +- {Z_MAX:.2f} sigma (the sampled range) stays {q.allowed} "
                            f"({side} end {x:g}), or give bounds to truncate the normal",
                        )
            elif not self.bounds[0] <= mean <= self.bounds[1]:
                raise ParameterError(f"{field}.mean", mean, f"inside bounds {list(self.bounds)}")
        elif self.distribution == "fixed":
            q.check(cast(float, self.value), f"{field}.value")

    # -- derived -------------------------------------------------------------------------------

    @property
    def varied(self) -> bool:
        """False for a fixed tolerance."""
        return self.distribution != "fixed"

    @property
    def nominal(self) -> float:
        """The nominal value: the normal's mean, the uniform's midpoint, the log-uniform's
        geometric midpoint ``sqrt(lower upper)``, the fixed value."""
        if self.distribution == "normal":
            return cast(float, self.mean)
        if self.distribution == "uniform":
            lo, hi = cast(tuple[float, float], self.bounds)
            return 0.5 * (lo + hi)
        if self.distribution == "loguniform":
            lo, hi = cast(tuple[float, float], self.bounds)
            return math.sqrt(lo) * math.sqrt(hi)
        return cast(float, self.value)

    @property
    def limits(self) -> tuple[float, float]:
        """``(lower, upper)`` of the tolerance box (corners, worst-case search): the bounds, or
        mean +- :data:`NORMAL_SEARCH_SIGMAS` sigma for a normal without bounds, or
        ``(value, value)`` for a fixed tolerance."""
        if self.bounds is not None:
            return self.bounds
        if self.distribution == "normal":
            mean, sigma = cast(float, self.mean), cast(float, self.sigma)
            return (mean - NORMAL_SEARCH_SIGMAS * sigma, mean + NORMAL_SEARCH_SIGMAS * sigma)
        v = cast(float, self.value)
        return (v, v)

    def ppf(self, u: ArrayLike) -> NDArray[np.float64]:
        """Inverse CDF: quantities for uniforms ``u`` in (0, 1), elementwise.

        Parameters
        ----------
        u : array_like, shape (m,)
            Uniforms; clipped to [2**-53, 1 - 2**-53].

        Returns
        -------
        ndarray, shape (m,)
            Values in the quantity's unit, inside :attr:`bounds` when there are bounds.
        """
        uu = np.clip(np.asarray(u, dtype=np.float64), _U_MIN, _U_MAX)
        if self.distribution == "fixed":
            return np.full(uu.shape, cast(float, self.value))
        if self.distribution == "uniform":
            lo, hi = cast(tuple[float, float], self.bounds)
            return np.asarray(np.clip(lo + uu * (hi - lo), lo, hi), dtype=np.float64)
        if self.distribution == "loguniform":
            lo, hi = cast(tuple[float, float], self.bounds)
            ratio = hi / lo
            if math.isfinite(ratio):
                return np.asarray(np.clip(lo * np.exp(uu * math.log(ratio)), lo, hi), dtype=np.float64)
            # Bounds whose ratio overflows (1e-300 and 1e300): in log space, where it does not.
            log_lo, log_hi = math.log(lo), math.log(hi)
            return np.asarray(np.clip(np.exp(log_lo + uu * (log_hi - log_lo)), lo, hi), dtype=np.float64)
        mean, sigma = cast(float, self.mean), cast(float, self.sigma)
        if self.bounds is None:
            return np.asarray(mean + sigma * special.ndtri(uu), dtype=np.float64)
        lo, hi = self.bounds
        a, b = (lo - mean) / sigma, (hi - mean) / sigma
        x = mean + sigma * np.asarray(stats.truncnorm.ppf(uu, a, b), dtype=np.float64)
        return np.asarray(np.clip(x, lo, hi), dtype=np.float64)

    def to_mapping(self) -> dict[str, Any]:
        """The TOML table of this tolerance (``{"distribution": ..., ...}``)."""
        d: dict[str, Any] = {"distribution": self.distribution}
        for key in ("mean", "sigma", "value"):
            if getattr(self, key) is not None:
                d[key] = getattr(self, key)
        if self.bounds is not None:
            d["bounds"] = list(self.bounds)
        return d

    @classmethod
    def from_mapping(cls, name: str, data: Any, *, source: str | None = None, prefix: str = "tolerances.") -> Tolerance:
        """A tolerance from its TOML table (or a bare number, meaning fixed)."""
        field = f"{prefix}{name}"
        if isinstance(data, (int, float)) and not isinstance(data, bool):
            data = {"distribution": "fixed", "value": data}
        if not isinstance(data, Mapping):
            raise ConfigError(
                field, data, 'a table such as {distribution = "normal", mean = 0.0, sigma = 1e-4}', source
            )
        dist = data.get("distribution")
        if dist is None:
            raise ConfigError(f"{field}.distribution", None, f"one of {', '.join(DISTRIBUTIONS)} (required)", source)
        if not isinstance(dist, str) or dist not in _KEYS:  # a list or a table is not hashable
            raise ConfigError(f"{field}.distribution", dist, f"one of {', '.join(DISTRIBUTIONS)}", source)
        required, optional = _KEYS[dist]
        for key in data:
            if key != "distribution" and key not in required + optional:
                raise ConfigError(
                    f"{field}.{key}",
                    data[key],
                    f"one of distribution, {', '.join(required + optional)} (for a {dist} tolerance)",
                    source,
                )
        for key in required:
            if key not in data:
                raise ConfigError(f"{field}.{key}", None, f"a value (required for a {dist} tolerance)", source)
        kwargs: dict[str, Any] = {}
        for key in ("mean", "sigma", "value"):
            if key in data:
                kwargs[key] = _number(data[key], f"{field}.{key}", source)
        if "bounds" in data:
            b = data["bounds"]
            if not isinstance(b, (list, tuple)) or len(b) != 2:
                raise ConfigError(f"{field}.bounds", b, "a list [lower, upper] of two numbers", source)
            kwargs["bounds"] = (
                _number(b[0], f"{field}.bounds[0]", source),
                _number(b[1], f"{field}.bounds[1]", source),
            )
        try:
            return cls(name, cast(Distribution, dist), **kwargs)
        except ConfigError as e:
            raise ConfigError(e.field, e.value, e.allowed, source if source is not None else e.source) from None
        except ParameterError as e:
            if source is None:
                raise
            raise ConfigError(e.field, e.value, e.allowed, source) from None


def _finite(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ConfigError(field, value, "a number")
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(field, v, "finite")
    return v


def _number(value: Any, field: str, source: str | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(field, value, "a number", source)
    return float(value)


@dataclass(frozen=True)
class ToleranceSpec:
    """The tolerances of a study: one :class:`Tolerance` per listed quantity; immutable.

    Build one from tolerances (``ToleranceSpec([Tolerance.normal("dx", 0.0, 2e-4)])``), from a
    mapping (:meth:`from_mapping`) or a TOML file (:meth:`from_toml`). The tolerances are kept
    in the canonical order of :data:`~peginsert.study.quantities.QUANTITIES`, whatever the order
    given, so equal specifications have equal hashes, columns and sampler dimensions.

    Attributes
    ----------
    tolerances : tuple of Tolerance
        In canonical order, one per quantity.
    """

    tolerances: tuple[Tolerance, ...] = ()

    def __post_init__(self) -> None:
        if isinstance(self.tolerances, (str, bytes)) or not hasattr(self.tolerances, "__iter__"):
            raise ConfigError("tolerances", type(self.tolerances).__name__, "a sequence of Tolerance objects")
        items = tuple(self.tolerances)
        for t in items:
            if not isinstance(t, Tolerance):
                raise ConfigError("tolerances", t, "Tolerance objects")
        seen: set[str] = set()
        for t in items:
            if t.name in seen:
                raise ConfigError(f"tolerances.{t.name}", t, "one tolerance per quantity (given twice)")
            seen.add(t.name)
        order = list(QUANTITIES)
        object.__setattr__(self, "tolerances", tuple(sorted(items, key=lambda t: order.index(t.name))))

    # -- access --------------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.tolerances)

    def __iter__(self) -> Iterator[Tolerance]:
        return iter(self.tolerances)

    def __contains__(self, name: object) -> bool:
        return any(t.name == name for t in self.tolerances)

    def __getitem__(self, name: str) -> Tolerance:
        for t in self.tolerances:
            if t.name == name:
                return t
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        """Every listed quantity, canonical order (the evaluator inputs and Parquet columns)."""
        return tuple(t.name for t in self.tolerances)

    @property
    def varied(self) -> tuple[str, ...]:
        """The quantities that are not fixed, canonical order (the samplers' dimensions)."""
        return tuple(t.name for t in self.tolerances if t.varied)

    def nominal(self) -> dict[str, float]:
        """Name -> nominal value (see :attr:`Tolerance.nominal`)."""
        return {t.name: t.nominal for t in self.tolerances}

    def limits(self) -> dict[str, tuple[float, float]]:
        """Name -> ``(lower, upper)`` of the tolerance box (see :attr:`Tolerance.limits`)."""
        return {t.name: t.limits for t in self.tolerances}

    # -- forms ---------------------------------------------------------------------------------

    def to_mapping(self) -> dict[str, dict[str, Any]]:
        """The ``[tolerances]`` table: name -> table of the tolerance."""
        return {t.name: t.to_mapping() for t in self.tolerances}

    @classmethod
    def from_mapping(
        cls, data: Mapping[str, Any], *, source: str | None = None, prefix: str = "tolerances."
    ) -> ToleranceSpec:
        """A specification from the contents of a ``[tolerances]`` table (name -> table or number).

        Raises :class:`~peginsert.ConfigError` for an unknown quantity, distribution or key, a
        missing key or a value of the wrong type, and :class:`~peginsert.ParameterError` (a
        ``ConfigError`` when ``source`` is given) for a value out of range; the error's ``field``
        is the dotted key, ``"tolerances.dx.sigma"``.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(
                prefix.rstrip(".") or "tolerances", data, "a table of tolerances, one per quantity", source
            )
        tolerances = []
        for name, value in data.items():
            if name not in QUANTITIES:
                raise ConfigError(f"{prefix}{name}", value, f"a quantity name, one of {', '.join(QUANTITIES)}", source)
            tolerances.append(Tolerance.from_mapping(name, value, source=source, prefix=prefix))
        return cls(tuple(tolerances))

    @classmethod
    def from_toml(cls, path: str | PathLike[str]) -> ToleranceSpec:
        """Read the ``[tolerances]`` table of a TOML file (other tables are ignored, so the file
        may hold the rest of a study's configuration)."""
        data, source = read_toml(path, "tolerances")
        if "tolerances" not in data:
            raise ConfigError("tolerances", None, "a [tolerances] table (this key is required)", source)
        return cls.from_mapping(data["tolerances"], source=source)

    @classmethod
    def coerce(cls, spec: ToleranceSpec | Mapping[str, Any] | str | PathLike[str]) -> ToleranceSpec:
        """``spec`` itself, or read from a TOML path, or built from a mapping (either the
        ``[tolerances]`` table's contents or a whole document holding one)."""
        if isinstance(spec, ToleranceSpec):
            return spec
        if isinstance(spec, (str, PathLike)):
            return cls.from_toml(spec)
        if isinstance(spec, Mapping):
            if "tolerances" in spec:
                return cls.from_mapping(spec["tolerances"])
            return cls.from_mapping(spec)
        raise ConfigError("spec", type(spec).__name__, "a ToleranceSpec, a mapping or a TOML path")

    def to_toml(self, path: str | PathLike[str] | None = None) -> str:
        """The specification as TOML text (a ``[tolerances]`` table); written to ``path`` too
        when one is given. :meth:`from_toml` reads it back equal."""
        lines = [
            "# peginsert study tolerances",
            "# SI units (m, rad); friction and servo scales dimensionless.",
            "[tolerances]",
        ]
        for t in self.tolerances:
            lines.append(f"{t.name} = {_inline(t.to_mapping())}")
        text = "\n".join(lines) + "\n"
        if path is not None:
            write_text_atomic(path, text)
        return text

    def config_hash(self, extra: Mapping[str, Any] | None = None) -> str:
        """A stable hex sha256 of the specification and ``extra`` (e.g. the evaluator's
        configuration and the sampler, seed and n): the same for equal inputs in any process,
        on any machine; different when any value differs."""
        return sha256_hex(canonical_json({"tolerances": self.to_mapping(), "extra": dict(extra or {})}))


def check_spec_not_empty(spec: ToleranceSpec) -> None:
    """Raise :class:`~peginsert.ConfigError` if ``spec`` lists no quantity: an evaluator learns
    the number of scenarios from its input arrays, so a study needs at least one (list a
    quantity as ``fixed`` at its nominal value to study the nominal scenario alone)."""
    if not spec.names:
        raise ConfigError(
            "tolerances",
            {},
            "at least one quantity (list one as fixed at its nominal value to study the nominal scenario)",
        )


def _inline(table: Mapping[str, Any]) -> str:
    """A one-level TOML inline table; floats as their repr (exact round trip)."""
    return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in table.items()) + " }"


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(float(v))

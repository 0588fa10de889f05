"""A study's configuration: the scenario whose plan is studied, the tolerances, the sampling,
and the robust-plan request; its TOML form and the embedded default
(``peginsert/data/default_study.toml``)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from importlib import resources
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from peginsert._toml import read_toml, tomllib
from peginsert.errors import ConfigError, ParameterError
from peginsert.files import check_input_file
from peginsert.insertion import SCENARIO_COLUMNS
from peginsert.plan_file import ROBUST_FORMS
from peginsert.scenario import (
    GUARD_WITHOUT_SENSOR,
    Scenario,
    read_controller_table,
    read_sensor_table,
    read_simulation_table,
)
from peginsert.scenario_columns import RULES, check_column
from peginsert.sensor import WristSensor
from peginsert.study.rare import RARE_SETTINGS, RareEventSettings
from peginsert.study.sampling import MAX_SAMPLES, SAMPLERS
from peginsert.study.tolerances import Tolerance, ToleranceSpec, check_spec_not_empty

__all__ = ["PLAN_FORMS", "StudyConfig", "check_rows_of"]

#: Which motion of the nominal plan a study verifies.
PLAN_FORMS: tuple[str, ...] = ("varying", "segments", "baseline")

_KIND_NAMES = {int: "an integer", float: "a number", str: "a string"}

_STUDY_KEYS = {
    "scenario",
    "n",
    "sampler",
    "seed",
    "chunk_size",
    "plan",
    "robust_probability",
    "robust_samples",
    "robust_heldout",
    "robust_forms",
}


@dataclass(frozen=True)
class StudyConfig:
    """Everything ``peginsert study`` needs.

    Attributes
    ----------
    scenario : Scenario
        The nominal scenario; its plan is the one studied.
    tolerances : ToleranceSpec
        The sampled (or fixed) quantities.
    n : int, default 10000
        Samples.
    sampler : {"sobol", "lhs", "random"}, default "sobol"
    seed : int, default 0
        Root seed: every sample's inputs derive from it and the sample's index.
    chunk_size : int, default 16384
        Samples per chunk (Rust call, Parquet file, unit of resumption).
    plan : {"varying", "segments", "baseline"}, default "varying"
        The nominal plan's motion to verify.
    robust_probability : float, default 0.0
        When > 0, also design the robust plans (:mod:`peginsert.study.robust`): per form, the
        fastest that inserts (under the force limit) with at least this probability.
    robust_samples : int, default 2048
        Parts of the design sample of those plans (drawn at indices from ``n`` on).
    robust_heldout : int, default 2048
        The study's first rows (at most ``n``) on which every robust form is judged.
    robust_forms : tuple of str, default all of ROBUST_FORMS
        Which robust forms to design (``touch_varying``, ``touch_segments``, ``segments``,
        ``constant``): a cell that will not run the 26 s constant speed need not design it (the
        speed-up over it is then not stated).
    sensor : WristSensor or None, default None
        The cell's wrist sensor (the study TOML's ``[sensor]`` table), for the touch-triggered
        robust forms; None: the scenario's, if it has one.
    rare : RareEventSettings, default RARE_SETTINGS
        The rare-event estimator's tunables (the study TOML's ``[rare]`` table), where the study
        asks for more than its held-out rows can show: its robust forms' estimates and
        ``peginsert verify --study``'s, which reproduces the study's figure with the same ones.
    """

    scenario: Scenario
    tolerances: ToleranceSpec
    n: int = 10000
    sampler: str = "sobol"
    seed: int = 0
    chunk_size: int = 16384
    plan: str = "varying"
    robust_probability: float = 0.0
    robust_samples: int = 2048
    robust_heldout: int = 2048
    sensor: WristSensor | None = None
    robust_forms: tuple[str, ...] = ROBUST_FORMS
    rare: RareEventSettings = RARE_SETTINGS

    def __post_init__(self) -> None:
        for name, kind, where in (
            ("scenario", Scenario, "peginsert.Scenario"),
            ("tolerances", ToleranceSpec, "peginsert.study.ToleranceSpec"),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ParameterError(name, type(getattr(self, name)).__name__, f"a {where}")
        for name in ("n", "chunk_size", "robust_samples", "robust_heldout"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ParameterError(name, v, "an integer >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ParameterError("seed", self.seed, "an integer >= 0")
        if self.sampler not in SAMPLERS:
            raise ParameterError("sampler", self.sampler, f"one of {', '.join(SAMPLERS)}")
        most = MAX_SAMPLES[self.sampler]
        if self.n > most:
            raise ParameterError("n", self.n, f"an integer in [1, {most}] for the {self.sampler} sampler")
        if self.plan not in PLAN_FORMS:
            raise ParameterError("plan", self.plan, f"one of {', '.join(PLAN_FORMS)}")
        forms = self.robust_forms
        if (
            not isinstance(forms, tuple)
            or not forms
            or any(f not in ROBUST_FORMS for f in forms)
            or len(set(forms)) != len(forms)
        ):
            raise ParameterError("robust_forms", forms, f"one or more of {', '.join(ROBUST_FORMS)}, each once")
        p = self.robust_probability
        if isinstance(p, bool) or not isinstance(p, (int, float)) or not 0.0 <= p < 1.0:
            raise ParameterError("robust_probability", p, "in [0, 1): 0 to skip the robust plan")
        if self.sensor is None and self.scenario.sensor is None and self.scenario.guard_speed is not None:
            raise ParameterError("motion.guard_speed", self.scenario.guard_speed, GUARD_WITHOUT_SENSOR)
        if not isinstance(self.rare, RareEventSettings):
            raise ParameterError("rare", type(self.rare).__name__, "a peginsert.study.RareEventSettings")
        if self.sensor is not None:
            if not isinstance(self.sensor, WristSensor):
                raise ParameterError("sensor", type(self.sensor).__name__, "a peginsert.sensor.WristSensor or None")
            self.sensor.check_step(self.scenario.dt)
        check_rows_of(self.tolerances, self.scenario)

    def replace(self, **changes: Any) -> StudyConfig:
        """A copy with some fields changed."""
        return replace(self, **changes)

    @classmethod
    def default(cls) -> StudyConfig:
        """The embedded default study."""
        text = resources.files("peginsert").joinpath("data/default_study.toml").read_text(encoding="utf-8")
        return cls.from_mapping(tomllib.loads(text), source="peginsert/data/default_study.toml")

    @classmethod
    def from_toml(cls, path: str | PathLike[str]) -> StudyConfig:
        """Read a study file: a ``[study]`` table and a ``[tolerances]`` table; optionally a
        ``[sensor]`` table, a ``[controller]`` table (replacing the scenario's) and a
        ``[simulation]`` table, which sets the scenario's integrator
        (``integrator``, default ``"rk4"``; ``rtol``, ``atol``, ``force_tol``) and, when given,
        its ``dt``."""
        data, source = read_toml(path, "study")
        return cls.from_mapping(data, source=source, base=Path(path).parent)

    @classmethod
    def from_mapping(
        cls, data: Mapping[str, Any], *, source: str | None = None, base: Path | None = None
    ) -> StudyConfig:
        """Build from a parsed TOML document."""
        if not isinstance(data, Mapping):
            raise ConfigError("<document>", data, "a TOML table", source)
        unknown = sorted(set(data) - {"study", "tolerances", "sensor", "simulation", "controller", "rare"})
        if unknown:
            raise ConfigError(
                unknown[0],
                data[unknown[0]],
                "one of the sections study, tolerances, sensor, controller, simulation, rare",
                source,
            )
        study = data.get("study", {})
        if not isinstance(study, Mapping):
            raise ConfigError("study", study, "a table", source)
        bad = sorted(set(study) - _STUDY_KEYS)
        if bad:
            raise ConfigError(f"study.{bad[0]}", study[bad[0]], f"one of {', '.join(sorted(_STUDY_KEYS))}", source)
        if "tolerances" not in data:
            raise ConfigError("tolerances", None, "a [tolerances] table (this key is required)", source)
        spec = ToleranceSpec.from_mapping(data["tolerances"], source=source)
        try:  # refused here, naming the file, rather than after the nominal plan
            check_spec_not_empty(spec)
        except ConfigError as e:
            raise ConfigError(e.field, e.value, e.allowed, source) from None
        where = study.get("scenario", "default")
        if not isinstance(where, str):
            raise ConfigError("study.scenario", where, '"default" or the path of a scenario TOML', source)
        if where == "default":
            scenario = Scenario.default()
        else:
            path = Path(where)
            if base is not None and not path.is_absolute():
                path = base / path
            try:
                check_input_file("study.scenario", path)
            except ParameterError as e:  # missing, a FIFO, a device, a directory: said as such
                allowed = f'"default" or the path of a scenario TOML: {e.allowed} ({path})'
                raise ConfigError("study.scenario", where, allowed, source) from None
            scenario = Scenario.from_toml(path)
        if "simulation" in data:  # the study's own [simulation] table replaces the scenario's
            simulation = read_simulation_table(data["simulation"], source)
            try:
                scenario = scenario.replace(**simulation)
            except ParameterError as e:
                raise ConfigError(f"simulation.{e.field}", e.value, e.allowed, source) from None
        if "controller" in data:  # the study's own [controller] table replaces the scenario's
            scenario = scenario.replace(controller=read_controller_table(data["controller"], source))
        kwargs: dict[str, Any] = {}
        if "robust_forms" in study:
            forms = study["robust_forms"]
            if not isinstance(forms, list) or not all(isinstance(f, str) for f in forms):
                raise ConfigError(
                    "study.robust_forms", forms, f"a list of form names ({', '.join(ROBUST_FORMS)})", source
                )
            kwargs["robust_forms"] = tuple(forms)
        for key, kind in (
            ("n", int),
            ("sampler", str),
            ("seed", int),
            ("chunk_size", int),
            ("plan", str),
            ("robust_probability", float),
            ("robust_samples", int),
            ("robust_heldout", int),
        ):
            if key in study:
                v = study[key]
                ok = (
                    isinstance(v, kind)
                    and not isinstance(v, bool)
                    or (kind is float and isinstance(v, int) and not isinstance(v, bool))
                )
                if not ok:
                    raise ConfigError(f"study.{key}", v, _KIND_NAMES[kind], source)
                kwargs[key] = float(v) if kind is float else v
        if "sensor" in data:
            kwargs["sensor"] = read_sensor_table(data["sensor"], source)
        if "rare" in data:
            kwargs["rare"] = _read_rare(data["rare"], source)
        try:
            return cls(scenario, spec, **kwargs)
        except ParameterError as e:  # a value out of range: name the key and the file
            key = f"study.{e.field}" if e.field in _STUDY_KEYS else e.field  # "sensor.sample_period" as it is
            raise ConfigError(key, e.value, e.allowed, source) from None


def _read_rare(table: Any, source: str | None) -> RareEventSettings:
    """A ``[rare]`` table as :class:`RareEventSettings`, errors naming ``rare.KEY`` and the file."""
    if not isinstance(table, Mapping):
        raise ConfigError("rare", table, "a table of the rare-event estimator's settings", source)
    keys = set(RareEventSettings.__dataclass_fields__)
    bad = sorted(set(table) - keys)
    if bad:
        raise ConfigError(f"rare.{bad[0]}", table[bad[0]], f"one of {', '.join(sorted(keys))}", source)
    try:
        return RareEventSettings(**table)
    except ParameterError as e:
        raise ConfigError(e.field, e.value, e.allowed, source) from None


def check_rows_of(spec: ToleranceSpec, scenario: Scenario) -> None:
    """Checks that every row the study can sample is one the core accepts: each tolerance's
    support (its smallest and largest sample) inside its column's range, and every rule between
    columns (:data:`~peginsert.scenario_columns.RULES`) kept by the worst pair of ends, a
    quantity the spec does not list taking the scenario's value. Raises
    :class:`~peginsert.ParameterError` naming the tolerance's key (``tolerances.NAME.bounds[1]``)
    before anything is planned."""
    nominal = dict(zip(SCENARIO_COLUMNS, (float(v) for v in scenario.row()), strict=True))
    ends: dict[str, tuple[float, float]] = {}
    for t in spec:
        lo, hi = (float(v) for v in t.ppf(np.array([0.0, 1.0])))  # the samplers' extreme uniforms
        for side, v in ((0, lo), (1, hi)):
            check_column(t.name, v, field=_end_field(t, side))
        ends[t.name] = (lo, hi)
    for r in RULES:
        assert r.factor > 0, r  # then the worst row has the largest column and the smallest of
        if r.column not in ends and r.of not in ends:
            continue  # the scenario's own values, checked by Scenario
        value = ends.get(r.column, (nominal[r.column],) * 2)[1]
        of_value = ends.get(r.of, (nominal[r.of],) * 2)[0]
        if r.holds(value, of_value):
            continue
        if r.column in ends:
            t = spec[r.column]
            raise ParameterError(_end_field(t, 1), _end_value(t, 1, value), f"{r.allowed(of_value)}: {r.doc}")
        t = spec[r.of]
        allowed = f"{r.allowed_of(value)}: {r.doc}"
        raise ParameterError(_end_field(t, 0), _end_value(t, 0, of_value), allowed)


def _end_value(t: Tolerance, side: int, sampled: float) -> float:
    """The value of the key :func:`_end_field` names: the bound as written, else the sample."""
    return t.bounds[side] if t.bounds is not None else sampled


def _end_field(t: Tolerance, side: int) -> str:
    """The key that sets a tolerance's lower (0) or upper (1) end."""
    if t.bounds is not None:
        return f"tolerances.{t.name}.bounds[{side}]"
    return f"tolerances.{t.name}.{'value' if t.distribution == 'fixed' else 'sigma'}"

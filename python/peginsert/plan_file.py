"""The plan file: one plan, exactly, as JSON (docs/method.md, "The plan file").

A :class:`PlanFile` holds the form of a plan, the controller :class:`~peginsert.program.Program`
that runs it (every knot of its command follows from it), the cell it was verified for (the
scenario by value: robot, parts, sensor, limits, simulation), when its verification starts and
ends, and its verdicts, each saying what it covers: the nominal part, and with a study the
held-out parts of the population. ``peginsert plan --plan-out`` and ``peginsert study
--plan-out`` write one; ``peginsert verify`` reads one back (or a V+ program) and verifies it.

Reading a file back gives the same program, bit for bit (JSON floats round-trip exactly), so
the same command and the same verification. The schema is versioned (:data:`SCHEMA`); a file of
another version, or whose stored command does not follow from its program, is refused.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from os import PathLike
from typing import Any

import numpy as np

from peginsert._core import __version__
from peginsert._toml import tomllib
from peginsert.errors import ConfigError, ParameterError
from peginsert.files import read_text_checked, write_text_atomic
from peginsert.profile import CommandProfile
from peginsert.program import Move, Program, Reaction
from peginsert.scenario import Scenario
from peginsert.trigger import Command

__all__ = ["FORMS", "PLAN_FORMS", "ROBUST_FORMS", "SCHEMA", "PlanFile", "command_dict", "nominal_verdict"]

#: The schema of the files this version writes and reads.
SCHEMA = "peginsert-plan/1"
#: The forms of ``peginsert plan`` (the nominal plan's motions) and of ``peginsert study`` (the
#: robust forms, designed on a sample and judged on held-out parts).
PLAN_FORMS: tuple[str, ...] = ("varying", "segments", "baseline")
ROBUST_FORMS: tuple[str, ...] = ("touch_varying", "touch_segments", "varying", "segments", "constant")
#: Every form a plan file holds, and how reports name it (a nominal plan with a sensor is
#: ``touch_varying`` or ``touch_segments``).
FORMS: dict[str, str] = {
    "varying": "varying-speed plan (unguarded)",
    "touch_varying": "touch-triggered, varying crossing",
    "touch_segments": "touch-triggered, constant-speed segments",
    "segments": "unguarded constant-speed segments",
    "baseline": "safe constant speed (unguarded, nominal)",
    "constant": "safe constant speed (unguarded)",
}


def _num(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(float(x)) else float(x)


def _move_dict(m: Move) -> dict[str, Any]:
    return {"to_m": m.to, "speed_mps": m.speed, "stop": m.stop, "phase": m.phase}


def _profile_dict(p: CommandProfile) -> dict[str, Any]:
    return {"knots": p.knots.tolist(), "phase_names": list(p.phase_names), "phase_ends": list(p.phase_ends)}


def command_dict(command: Command) -> dict[str, Any]:
    """A command as plain data (SI units): ``kind`` ``"profile"`` with the profile's ``knots``
    (rows ``t, z, v, a``), ``phase_names`` and ``phase_ends``; or ``"touch_triggered"`` with its
    ``profile``, ``crossing``, ``arm_from_s``, ``arm_until_s``, ``finish_speed_mps``,
    ``acceleration_mps2`` and ``target_m``."""
    if isinstance(command, CommandProfile):
        return {"kind": "profile", **_profile_dict(command)}
    return {
        "kind": "touch_triggered",
        "profile": _profile_dict(command.profile),
        "crossing": _profile_dict(command.crossing),
        "arm_from_s": command.arm_from,
        "arm_until_s": command.arm_until,
        "finish_speed_mps": command.finish_speed,
        "acceleration_mps2": command.acceleration,
        "target_m": command.target,
    }


def nominal_verdict(motion: Any, scenario: Scenario) -> dict[str, Any]:
    """What the verification of a :class:`~peginsert.planner.Motion` on the scenario's own part
    found, as data that says it covers the nominal part only."""
    return {
        "covers": "the nominal part (the scenario's own misalignment and parts); a population is peginsert study's",
        "safe": bool(motion.safe),
        "status": motion.verification.status.label,
        "peak_force_n": _num(motion.peak_force_n),
        "force_limit_n": scenario.force_limit,
        "force_limit_kind": scenario.force_limit_kind,
        "peak_sensor_moment_nm": _num(motion.peak_sensor_moment_nm),
        "cycle_time_s": _num(motion.cycle_time_s),
        "final_depth_m": _num(motion.final_depth),
    }


@dataclass(frozen=True)
class PlanFile:
    """One plan, as ``peginsert verify`` reads it.

    Attributes
    ----------
    form : str
        One of :data:`FORMS`.
    program : Program
        What the controller runs.
    scenario : Scenario
        The cell the plan was verified for.
    window_start_s, cycle_time_s : float
        When the verification starts, and the (latest) cycle time (s, profile time).
    judged_until_s : float or None
        Until when a judgement simulates it (the robust constant speed's is judged over its
        crossing only); None: the whole motion.
    nominal : dict
        The verdict on the nominal part (:func:`nominal_verdict`).
    population : dict or None
        With a study: ``covers``, the held-out ``success_probability`` and its ``success_ci``,
        ``design_samples``, ``heldout_samples``, ``peak_force_p99_n``, the requested
        ``probability``.
    study : dict or None
        The study it came from: ``config_hash``, ``seed``, ``n``, ``sampler``, ``design_rows``,
        ``heldout_rows``.
    margins : dict or None
        The plan's margins on its assumptions (:meth:`~peginsert.planner.margins.Margin.to_dict`).
    """

    form: str
    program: Program
    scenario: Scenario
    window_start_s: float
    cycle_time_s: float
    judged_until_s: float | None = None
    nominal: dict[str, Any] | None = None
    population: dict[str, Any] | None = None
    study: dict[str, Any] | None = None
    margins: dict[str, Any] | None = None

    def command(self) -> Command:
        """The command the verifier follows: the program's, in this cell (its sensor and
        controller)."""
        return self.program.command(self.scenario.timing)

    def to_dict(self) -> dict[str, Any]:
        """The file's JSON object (see the module docstring and docs/method.md)."""
        p = self.program
        return {
            "schema": SCHEMA,
            "peginsert_version": __version__,
            "form": self.form,
            "name": FORMS[self.form],
            "touch_triggered": p.touch_triggered,
            "program": {
                "start_height_m": p.start_height,
                "acceleration_mps2": p.acceleration,
                "moves": [_move_dict(m) for m in p.moves],
                "reaction": None
                if p.reaction is None
                else {
                    "signal": p.reaction.signal,
                    "crossing": [_move_dict(m) for m in p.reaction.crossing],
                    "finish": _move_dict(p.reaction.finish),
                    "no_touch": [_move_dict(m) for m in p.reaction.no_touch],
                },
            },
            "command": command_dict(self.command()),
            "window_start_s": self.window_start_s,
            "cycle_time_s": self.cycle_time_s,
            "judged_until_s": self.judged_until_s,
            "cell": {"scenario": tomllib.loads(self.scenario.to_toml())},
            "verdicts": {"nominal": self.nominal, "population": self.population},
            "study": self.study,
            "margins": self.margins,
        }

    def write(self, path: str | PathLike[str]) -> None:
        """Write the file (strict JSON, UTF-8), atomically."""
        write_text_atomic(path, json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n")

    @classmethod
    def read(cls, path: str | PathLike[str]) -> PlanFile:
        """Read a plan file; :class:`~peginsert.errors.ConfigError` naming the key otherwise."""
        text = read_text_checked("plan file", path)
        try:
            data = json.loads(text)
        except json.JSONDecodeError as e:
            raise ConfigError("plan file", str(path), f"JSON ({e.msg} at line {e.lineno})") from None
        return cls.from_dict(data, source=str(path))

    @classmethod
    def from_dict(cls, data: Any, *, source: str | None = None) -> PlanFile:
        """The plan of a plan file's JSON object."""
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            got = data.get("schema") if isinstance(data, dict) else type(data).__name__
            raise ConfigError("schema", got, f'"{SCHEMA}" (a plan file of this version)', source)
        unknown = sorted(set(data) - _TOP_KEYS)
        if unknown:  # a key this version does not write is a typo or another tool's: refused
            raise ConfigError(
                unknown[0], data[unknown[0]], f"a key of {SCHEMA}: {', '.join(sorted(_TOP_KEYS))}", source
            )
        form = _get(data, "form", str, source)
        if form not in FORMS:
            raise ConfigError("form", form, f"one of {', '.join(FORMS)}", source)
        prog = _get(data, "program", dict, source)
        reaction = prog.get("reaction")
        try:
            program = _program(prog, reaction, source)
        except ParameterError as e:  # a move's number, named by the file's key
            raise ConfigError(f"program.{_json_key(e.field)}", e.value, e.allowed, source) from None
        cell = _get(data, "cell", dict, source)
        scenario = Scenario.from_mapping(_get(cell, "scenario", dict, source, "cell."), source=source)
        judged = data.get("judged_until_s")
        verdicts = data.get("verdicts") or {}
        out = cls(
            form,
            program,
            scenario,
            _get(data, "window_start_s", float, source),
            _get(data, "cycle_time_s", float, source),
            None if judged is None else float(judged),
            verdicts.get("nominal"),
            verdicts.get("population"),
            data.get("study"),
            data.get("margins"),
        )
        stored = data.get("command")
        if stored is not None and not _same_command(stored, command_dict(out.command())):
            raise ConfigError(
                "command",
                "the stored command",
                "the command its program gives in its cell (was the file edited?)",
                source,
            )
        return out


#: The top-level keys of a plan file (what :meth:`PlanFile.to_dict` writes).
_TOP_KEYS = frozenset(
    {
        "schema",
        "peginsert_version",
        "form",
        "name",
        "touch_triggered",
        "program",
        "command",
        "window_start_s",
        "cycle_time_s",
        "judged_until_s",
        "cell",
        "verdicts",
        "study",
        "margins",
    }
)


def _program(prog: dict[str, Any], reaction: Any, source: str | None) -> Program:
    """The :class:`Program` of a plan file's ``program`` object (its moves checked by
    ``Program`` under their own names)."""
    where = "program.reaction."
    if reaction is not None and not isinstance(reaction, dict):
        raise ConfigError(
            "program.reaction", reaction, "an object (signal, crossing, finish, no_touch) or null", source
        )

    def moves(d: dict[str, Any], key: str, prefix: str) -> tuple[Move, ...]:
        return tuple(_move(m, f"{prefix}{key}[{i}]", source) for i, m in enumerate(_get(d, key, list, source, prefix)))

    return Program(
        _get(prog, "start_height_m", float, source, "program."),
        _get(prog, "acceleration_mps2", float, source, "program."),
        moves(prog, "moves", "program."),
        None
        if reaction is None
        else Reaction(
            int(_get(reaction, "signal", int, source, where)),
            moves(reaction, "crossing", where),
            _move(_get(reaction, "finish", dict, source, where), where + "finish", source),
            moves(reaction, "no_touch", where),
        ),
    )


#: A program's names (``Program``, ``Move``) and the plan file's keys for them.
_KEYS = {"to": "to_m", "speed": "speed_mps", "start_height": "start_height_m", "acceleration": "acceleration_mps2"}


def _json_key(field: str) -> str:
    """The plan file's key of a program's field (``moves[1].speed`` -> ``moves[1].speed_mps``)."""
    head, _, last = field.rpartition(".")
    return (head + "." if head else "") + _KEYS.get(last, last)


def _get(d: dict[str, Any], key: str, kind: type, source: str | None, prefix: str = "") -> Any:
    if key not in d:
        raise ConfigError(prefix + key, None, f"a {kind.__name__}", source)
    v = d[key]
    if kind is float and isinstance(v, int) and not isinstance(v, bool):
        v = float(v)
    if not isinstance(v, kind) or isinstance(v, bool) and kind is not bool:
        raise ConfigError(prefix + key, v, f"a {kind.__name__}", source)
    return v


def _move(d: Any, where: str, source: str | None) -> Move:
    if not isinstance(d, dict):
        raise ConfigError(where, d, "a move: to_m, speed_mps, stop, phase", source)
    return Move(
        _get(d, "to_m", float, source, where + "."),
        _get(d, "speed_mps", float, source, where + "."),
        _get(d, "stop", bool, source, where + "."),
        _get(d, "phase", str, source, where + "."),
    )


def _same_command(a: Any, b: Any) -> bool:
    """Two command dicts equal, their arrays bit for bit."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_command(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same_command(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) or isinstance(b, float):
        return bool(np.float64(a) == np.float64(b))
    return bool(a == b)

"""The robot library: the embedded robots, by name, with what their makers publish.

Each entry is a robot TOML in the package (``data/adept_one.toml`` and ``data/robots/*.toml``),
in the format :meth:`peginsert.Scara.from_toml` reads. A value whose line comment says
``published`` comes from the maker's datasheet (named in the file's header); every other value is
illustrative. A scenario selects one with ``robot = "NAME"``.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from importlib import resources
from typing import Any

from peginsert._toml import tomllib
from peginsert.errors import ConfigError
from peginsert.robot import Scara

__all__ = ["RobotEntry", "library", "load_robot", "robot_names"]

#: The library's files inside the package: the default robot where other code loads it, then
#: the others.
_DEFAULT_FILE = "data/adept_one.toml"
_LIBRARY_DIR = "data/robots"

_KEY_LINE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=[^#]*#(.*)$")
_SOURCE_LINE = re.compile(r"^#\s*SOURCE:\s*(.+)$")
_CONTROLLER_LINE = re.compile(r"^#\s*CONTROLLER:\s*([a-z]+)")


@dataclass(frozen=True)
class RobotEntry:
    """One robot of the library.

    Attributes
    ----------
    name : str
        The name a scenario selects it by (``robot = "adept_cobra_s600"``): the file's stem.
    title : str
        The robot's own ``name`` (for reports).
    file : str
        The file inside the package (``"data/robots/adept_cobra_s600.toml"``).
    reach_m : float
        ``a1 + a2`` (m): the horizontal distance from joint 1 to the wrist axis at full stretch.
    published : tuple of str
        The robot fields whose values the maker publishes (their line comment says
        ``published``); all others are illustrative.
    source : str or None
        The datasheet the published values come from (the header's ``# SOURCE:`` line).
    controller : str
        Its controller's kind (:data:`peginsert.controller.CONTROLLER_KINDS`; the header's
        ``# CONTROLLER:`` line, default ``"vplus"``): a scenario's controller when it has no
        ``[controller]`` table.
    """

    name: str
    title: str
    file: str
    reach_m: float
    published: tuple[str, ...]
    source: str | None
    controller: str = "vplus"

    def load(self) -> Scara:
        """The robot, as :meth:`peginsert.Scara.from_toml` reads its file."""
        return _load(self.file)

    def to_dict(self) -> dict[str, Any]:
        """The entry as plain JSON-ready values."""
        return {
            "name": self.name,
            "title": self.title,
            "file": self.file,
            "reach_m": self.reach_m,
            "published": list(self.published),
            "source": self.source,
            "controller": self.controller,
        }


def library() -> tuple[RobotEntry, ...]:
    """Every embedded robot, the default (``adept_one``) first, then by name."""
    return _library()


def robot_names() -> tuple[str, ...]:
    """The names a scenario's ``robot = "NAME"`` accepts."""
    return tuple(e.name for e in _library())


def load_robot(name: str, *, field: str = "robot", source: str | None = None) -> Scara:
    """The library's robot ``name``; a :class:`~peginsert.ConfigError` on ``field`` (in
    ``source``) listing the known names otherwise."""
    for entry in _library():
        if entry.name == name:
            return Scara.adept_one() if entry.file == _DEFAULT_FILE else entry.load()
    known = ", ".join(f'"{n}"' for n in robot_names())
    raise ConfigError(
        field, name, f"one of the library's robots ({known}), a robot TOML file, or a [robot] table", source
    )


@functools.lru_cache(maxsize=1)
def _library() -> tuple[RobotEntry, ...]:
    root = resources.files("peginsert")
    files = [_DEFAULT_FILE]
    directory = root.joinpath(_LIBRARY_DIR)
    if directory.is_dir():
        files += sorted(f"{_LIBRARY_DIR}/{p.name}" for p in directory.iterdir() if p.name.endswith(".toml"))
    return tuple(_entry(f) for f in files)


def _entry(file: str) -> RobotEntry:
    text = resources.files("peginsert").joinpath(file).read_text(encoding="utf-8")
    data = tomllib.loads(text)
    a1, a2 = data["link_lengths"]
    published: list[str] = []
    source = None
    controller = "vplus"
    for line in text.splitlines():
        c = _CONTROLLER_LINE.match(line.strip())
        if c:
            controller = c.group(1)
        m = _SOURCE_LINE.match(line.strip())
        if m and source is None:
            source = m.group(1).strip()
        m = _KEY_LINE.match(line.strip())
        if m and re.search(r"\bpublished\b", m.group(2).lower()) and m.group(1) not in published:
            published.append(m.group(1))
    stem = file.rsplit("/", 1)[-1].removesuffix(".toml")
    return RobotEntry(
        stem,
        str(data.get("name", stem)),
        file,
        round(float(a1) + float(a2), 12),
        tuple(published),
        source,
        controller,
    )


@functools.cache
def _load(file: str) -> Scara:
    text = resources.files("peginsert").joinpath(file).read_text(encoding="utf-8")
    return Scara.from_mapping(tomllib.loads(text), source=f"peginsert/{file}")

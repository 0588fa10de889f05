"""Adept V+ programs: :func:`write_vplus` writes a :class:`~peginsert.program.Program` as V+,
and :func:`read_vplus` reads the subset it writes back into the same program (docs/method.md,
"The V+ subset"), so that a program edited by hand can be verified."""

from __future__ import annotations

from peginsert.vplus.read import read_vplus
from peginsert.vplus.write import APPROACH, SOURCES, TOUCH_LOCATION, TOUCH_SIGNAL, write_vplus

__all__ = ["APPROACH", "SOURCES", "TOUCH_LOCATION", "TOUCH_SIGNAL", "read_vplus", "write_vplus"]

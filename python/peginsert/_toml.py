"""Reading configuration files: TOML, with errors that name the file."""

from __future__ import annotations

import os
import sys
from os import PathLike
from typing import Any

from peginsert.errors import ConfigError
from peginsert.files import MAX_INPUT_BYTES, not_regular

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["read_toml", "tomllib"]


def read_toml(path: str | PathLike[str], what: str) -> tuple[dict[str, Any], str]:
    """``(document, source)`` of the TOML file ``path``; a missing file, anything but a regular
    file (a directory, a FIFO or a device, which would be read forever or never), a file over
    :data:`~peginsert.files.MAX_INPUT_BYTES`, text that is not UTF-8 or malformed TOML is a
    :class:`~peginsert.ConfigError` naming the file (``what`` says which kind it should be)."""
    source = str(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise ConfigError("<file>", source, f"an existing {what} file", source=source) from None
    except OSError as e:
        raise ConfigError("<file>", source, f"a readable {what} file ({e.strerror})", source=source) from None
    kind = not_regular(mode)
    if kind is not None:
        raise ConfigError("<file>", source, f"a {what} file (this is {kind})", source=source)
    with open(path, "rb") as f:
        data = f.read(MAX_INPUT_BYTES + 1)
    if len(data) > MAX_INPUT_BYTES:
        raise ConfigError("<file>", source, f"a {what} file of at most {MAX_INPUT_BYTES} bytes", source=source)
    try:
        return tomllib.loads(data.decode("utf-8")), source
    except UnicodeDecodeError as e:
        raise ConfigError("<file>", source, f"UTF-8 text ({e.reason} at byte {e.start})", source=source) from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError("<file>", source, f"valid TOML ({e})", source=source) from None

"""Reading configuration files: TOML, with errors that name the file."""

from __future__ import annotations

import sys
from os import PathLike
from typing import Any

from peginsert.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["read_toml", "tomllib"]


def read_toml(path: str | PathLike[str], what: str) -> tuple[dict[str, Any], str]:
    """``(document, source)`` of the TOML file ``path``; a missing file, a directory, text that is
    not UTF-8 or malformed TOML is a :class:`~peginsert.ConfigError` naming the file (``what``
    says which kind it should be)."""
    source = str(path)
    try:
        with open(path, "rb") as f:
            return tomllib.load(f), source
    except FileNotFoundError:
        raise ConfigError("<file>", source, f"an existing {what} file", source=source) from None
    except IsADirectoryError:
        raise ConfigError("<file>", source, f"a {what} file (this is a directory)", source=source) from None
    except UnicodeDecodeError as e:
        raise ConfigError("<file>", source, f"UTF-8 text ({e.reason} at byte {e.start})", source=source) from None
    except tomllib.TOMLDecodeError as e:
        raise ConfigError("<file>", source, f"valid TOML ({e})", source=source) from None

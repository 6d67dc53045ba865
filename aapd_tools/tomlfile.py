"""Read a TOML parameter file into a validated object, errors as one `ConfigError` line."""

from __future__ import annotations

import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from aapd_tools.errors import ConfigError

__all__ = ["load_toml"]

T = TypeVar("T")


def load_toml(path: Path | str, what: str, parse: Callable[[dict[str, Any]], T]) -> T:
    """Read ``path`` as TOML and build an object from it with ``parse``.

    Args:
        path: the TOML file (UTF-8).
        what: what the file is, for the messages (``"config"``, ``"topic map"``).
        parse: document -> object; raises `ConfigError` on a bad key.

    Returns:
        ``parse(document)``.

    Raises:
        ConfigError: unreadable file, bad TOML or UTF-8, or ``parse``'s error; every
            message starts with the path.
    """
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        msg = f"{path}: cannot read {what} ({err.strerror or err})"
        raise ConfigError(msg) from err
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        msg = f"{path}: not valid TOML ({err})"
        raise ConfigError(msg) from err
    try:
        return parse(doc)
    except ConfigError as err:
        msg = f"{path}: {err}"
        raise ConfigError(msg) from err

"""Reading the project's TOML files (boom, params, thresholds, tolerances) with one-line errors."""
from __future__ import annotations

import tomllib
from pathlib import Path

from tcpest.errors import ConfigError


def read_toml(path: str | Path, kind: str, option: str | None = None) -> dict:
    """Parse a TOML file; ConfigError naming the file when it is missing or not valid TOML.

    ``kind`` names the file in messages ("boom", "params", ...); ``option`` the command-line
    option that passes it (e.g. "--boom").
    """
    p = Path(path)
    how = f" with {option}" if option else ""
    if p.is_dir():
        raise ConfigError(f"{p}: is a directory, not a {kind} file; pass a TOML file{how}")
    if not p.is_file():
        raise ConfigError(f"{p}: {kind} file not found; pass an existing TOML file{how}")
    try:
        return tomllib.loads(p.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: not a valid TOML {kind} file ({exc})") from None

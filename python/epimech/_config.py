"""Configurations from Python arguments: a TOML file, a nested dict and overrides."""

from __future__ import annotations

import os
from typing import Any, Dict, List, Optional, Tuple

from . import _epimech

#: The ``output.data_file`` value that names the measured series built into the package.
EMBEDDED = "embedded"

Inputs = Tuple[Optional[str], List[Tuple[str, Any]]]


def default_config() -> Dict[str, Dict[str, Any]]:
    """The default configuration as a nested dict: ``{section: {field: value}}``."""
    return _epimech.default_config()


def _flatten(d: Dict[str, Any], where: str) -> List[Tuple[str, Any]]:
    out: List[Tuple[str, Any]] = []
    for k, v in d.items():
        if not isinstance(k, str):
            raise TypeError(f"{where}: configuration keys are strings, got {k!r}")
        k = k.replace("__", ".")
        if "." not in k and isinstance(v, dict):
            for f, x in v.items():
                if not isinstance(f, str):
                    raise TypeError(f"{where}: key {k}.{f!r} is not a string")
                out.append((f"{k}.{f}", x))
        else:
            # A key without a dot is passed on so that the error lists the sections.
            out.append((k, v))
    return out


def inputs(config: Any, overrides: Dict[str, Any]) -> Inputs:
    """(TOML file or None, [(dotted key, value)]) of a config argument and overrides."""
    if config is None:
        file, pairs = None, []
    elif isinstance(config, (str, os.PathLike)):
        file, pairs = os.fspath(config), []
    elif isinstance(config, dict):
        file, pairs = None, _flatten(config, "config")
    else:
        raise TypeError(
            f"config must be None, a path to a TOML file or a dict, not {type(config).__name__}"
        )
    pairs += _flatten(overrides, "override")
    for key, value in pairs:
        if key != "output.data_file" or not isinstance(value, (str, os.PathLike)):
            continue
        path = os.fspath(value)
        if path and path != EMBEDDED:
            # Set on purpose, so a missing or malformed file is an error, not a warning.
            if not os.path.isfile(path):
                raise FileNotFoundError(2, f"output.data_file = {path!r}: no such file", path)
            _epimech.read_series(path)
    return file, pairs


def parse_assignment(text: str) -> Tuple[str, Any]:
    """``"key=value"`` as ``epimech run --set`` reads it: the value in TOML syntax
    (``true``, ``3``, ``2.5``, ``[0.0, 1.0]``, ``"free"``), else a bare string."""
    if not isinstance(text, str):
        raise TypeError(f"assignment must be a str 'key=value', not {type(text).__name__}")
    return _epimech.parse_assignment(text)


def resolve_config(config: Any = None, **overrides: Any) -> Dict[str, Dict[str, Any]]:
    """The full, validated configuration that ``run(config, **overrides)`` would use."""
    return _epimech.resolve_config(*inputs(config, overrides))


def config_to_toml(config: Any = None, **overrides: Any) -> str:
    """The resolved configuration as commented TOML, for ``epimech run FILE``."""
    return _epimech.config_to_toml(*inputs(config, overrides))

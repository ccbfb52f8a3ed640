"""A config from a file, a mapping or a Config, with dotted overrides (``--set key=value``).

Files are read by the hardened loader of :mod:`fpijax._yaml` (strict UTF-8, 1 MiB, depth
and alias limits, duplicate keys refused, YAML 1.2 scalars).
"""

from __future__ import annotations

import os
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fpijax._errors import ConfigError, YamlError, clip, describe, key_text
from fpijax._filekind import file_kind
from fpijax._yaml import MAX_BYTES, decode, loads
from fpijax.config._build import did_you_mean, from_dict
from fpijax.config._config import Config, plain
from fpijax.config._schema import RESERVED, SECTIONS

# --------------------------------------------------------------------------------------
# YAML loading: fpijax/_yaml.py (YAML 1.2 core-schema scalars, so `1e-4` is a float and
# `1:30`, `010`, `1_000`, `yes` are text; strict UTF-8; size, depth and alias limits;
# duplicate keys refused).
# --------------------------------------------------------------------------------------


def parse_yaml(text: str, where: str = "YAML") -> Any:
    """Parse YAML text under the rules of :mod:`fpijax._yaml` (ConfigError otherwise)."""
    try:
        return loads(text)
    except YamlError as exc:
        raise ConfigError(f"{where}: {exc}") from None


# --------------------------------------------------------------------------------------
# Loading.
# --------------------------------------------------------------------------------------


def _set_dotted(raw: dict, key: str, value: Any) -> None:
    if not isinstance(key, str):
        raise ConfigError(f"{describe(key)}: allowed: a dotted key like 'plant.m2'")
    if "." not in key:
        raw[key] = value
        return
    # `sweep.plant.m2={...}` sets one sweep axis: reserved sections take dotted names.
    section, name = key.split(".", 1)
    if not section or not name or ("." in name and section not in RESERVED):
        raise ConfigError(f"{key_text(key)}: got {describe(value)}; allowed: a key like 'plant.m2'")
    if section not in SECTIONS and section not in RESERVED:
        raise ConfigError(
            f"{key_text(key)}: unknown section '{key_text(section)}'"
            f"{did_you_mean(section, [*SECTIONS, *RESERVED])}; allowed sections: "
            + ", ".join([*SECTIONS, *RESERVED])
        )
    node = raw.setdefault(section, {})
    if node is None:
        node = raw[section] = {}
    if not isinstance(node, dict):
        raise ConfigError(f"{section}: got {describe(node)}; allowed: a mapping")
    node[name] = value


def parse_set(assignments: list[str] | None) -> dict[str, Any]:
    """``["plant.m2=1.5", ...]`` → ``{"plant.m2": 1.5}``; values parse as YAML scalars."""
    out: dict[str, Any] = {}
    for item in assignments or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(
                f"--set: got {describe(item)}; allowed: dotted.key=value, e.g. plant.m2=1.5"
            )
        out[key] = parse_yaml(text, f"--set {key_text(key)}") if text.strip() else None
    return out


def normalize_overrides(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Python keyword overrides: ``plant__m2=1.5`` and ``{"plant.m2": 1.5}`` both work."""
    return {k.replace("__", "."): v for k, v in overrides.items()}


def _read_bytes(path: Path) -> bytes:
    """At most MAX_BYTES + 1 bytes of ``path``; never blocks on a FIFO without a writer."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    fd = os.open(path, flags)
    try:
        mode = os.fstat(fd).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(21, "Is a directory")
        if not stat.S_ISREG(mode):  # checked on the open file: no swap after a stat() races it
            raise ConfigError(
                f"{clip(str(path), 200)}: is {file_kind(mode)}, not a config file; give "
                "a YAML file"
            )
        chunks, size = [], 0
        while size <= MAX_BYTES:
            chunk = os.read(fd, MAX_BYTES + 1 - size)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        return b"".join(chunks)
    finally:
        os.close(fd)


def read_raw(path: str | Path) -> dict:
    """Read a YAML file into a mapping, with clear errors for missing or malformed files."""
    path = Path(path)
    where = clip(str(path), 200)
    try:
        data = _read_bytes(path)
    except OSError as exc:
        raise ConfigError(
            f"{where}: cannot read the config file ({exc.strerror or exc})"
        ) from None
    try:
        raw = loads(decode(data))
    except YamlError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: got {describe(raw)}; allowed: a mapping of sections")
    raw.setdefault("name", path.stem)
    return raw


def _resolved_raw(config: Config, overrides: Mapping[str, Any]) -> dict:
    """A resolved config as a raw mapping. Where the overrides change ``plant.type``, only
    name, description and the reserved sections carry over: the old type's resolved
    defaults must not stick to the new type."""
    new_type = overrides.get("plant.type", config.plant["type"])
    raw = config.to_dict()
    if new_type != config.plant["type"]:
        raw = {k: v for k, v in raw.items() if k not in SECTIONS}
        return raw
    if overrides.get("model.type", raw["model"]["type"]) != raw["model"]["type"]:
        raw["model"] = {}  # the old model type's resolved values must not stick to the new
    # A law or kinematic design of its own: the old one's keys go with it.
    for key, decl in (("law", config.law), ("kinematic", config.kinematic)):
        new = overrides.get(f"controller.{key}", decl.name)
        if getattr(new, "name", new) != decl.name:
            for name in decl.params:
                raw["controller"].pop(name, None)
    return raw


def load_config(
    source: str | Path | Mapping | Config | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> Config:
    """Resolve a config from a YAML path, a mapping or a Config, then apply dotted overrides.

    A file's ``name`` defaults to the file's stem (``sweeps/m2.yaml`` → ``m2``). The defaults
    of every section follow ``plant.type``, whether the file or an override sets it.
    """
    overrides = dict(overrides or {})
    if isinstance(source, Config):
        raw = _resolved_raw(source, overrides)
    elif isinstance(source, Mapping):
        raw = plain(source)
    elif source is None:
        raw = {}
    elif isinstance(source, (str, os.PathLike)):
        raw = read_raw(source)
    else:
        raise ConfigError(
            f"config: got {describe(source)}; allowed: a YAML file path, a mapping of "
            "sections, a Config or None"
        )
    for key, value in overrides.items():
        _set_dotted(raw, key, value)
    return from_dict(raw)

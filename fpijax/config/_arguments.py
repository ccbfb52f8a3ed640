"""Argument checks of the public entry points (issue 19): a wrong type or value is a
ConfigError naming the argument, before anything is read, locked, written or computed.

- ``config``: a YAML path (str or os.PathLike of str), a mapping, a :class:`Config` or None.
  A path that is not a regular file (a FIFO, a device, a socket, a folder) is refused
  without being opened: a FIFO with no writer would otherwise read as an empty file, the
  default preset.
- ``devices``: None or an integer from 1 to :func:`max_devices`. On CPU each device is a
  thread of XLA's (``jax_num_cpu_devices``), so more than the machine's cores (100000, say)
  only stalls XLA's start; an accelerator machine has fewer accelerators than cores.
- ``XLA_FLAGS``: XLA aborts the whole process (``LOG(FATAL)``, exit 1) on a flag it does not
  know, when its backend starts; :func:`check_xla_flags` starts one in a short subprocess
  first, so that the CLI can refuse the flags before it takes a lock.

No JAX here (the CLI imports this module to check its arguments).
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fpijax._errors import ConfigError, describe
from fpijax._filekind import file_kind
from fpijax.config._config import Config

_PATH_KINDS = "a YAML path (str or pathlib.Path), a mapping, a fpijax.Config or None"


def config_path(value: Any, what: str = "config") -> None:
    """Refuse a config path that is not a regular file (a FIFO, a device, a socket, a
    folder) without opening it; a missing file is left to the loader, which names it."""
    text = os.fspath(value)
    where = describe(text)
    if not text or "\x00" in text:
        raise ConfigError(f"{what}: got {where}; allowed: the path of a YAML file")
    try:
        mode = os.stat(text).st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise ConfigError(f"{where}: cannot read the config file ({exc.strerror})") from None
    if not stat.S_ISREG(mode):
        raise ConfigError(
            f"{where}: {file_kind(mode)}, not a config file; allowed: a YAML file (it is not "
            "opened: a pipe or device would block, or read as an empty config)"
        )


def config_source(value: Any, what: str = "config") -> None:
    """Refuse (ConfigError naming ``what``) a config that is not one of the accepted kinds,
    and a path that is not a regular file (:func:`config_path`)."""
    if value is None or isinstance(value, (Mapping, Config)):
        return
    if isinstance(value, (str, os.PathLike)) and isinstance(os.fspath(value), str):
        config_path(value, what)
        return
    raise ConfigError(
        f"{what}: got {type(value).__name__} {describe(value)}; allowed: {_PATH_KINDS}"
    )


def max_devices() -> int:
    """The most devices a sweep may ask for: the machine's CPU cores (on CPU, a device is
    one of XLA's threads; an accelerator machine has fewer accelerators than cores)."""
    return max(os.cpu_count() or 1, 1)


def devices(value: Any, what: str = "devices") -> None:
    """Refuse a device count that is not None or an integer from 1 to :func:`max_devices`."""
    if value is None:
        return
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(
            f"{what}: got {type(value).__name__} {describe(value)}; allowed: an integer "
            f"from 1 to {max_devices()}, or None (all)"
        )
    if not 1 <= value <= max_devices():
        raise ConfigError(
            f"{what}: got {value}; allowed: an integer from 1 to {max_devices()} (this "
            f"machine has {os.cpu_count() or 1} CPU cores; a CPU device is one core's thread)"
        )


def positive_int(value: Any, what: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{what}: got {describe(value)}; allowed: an integer >= 1")


def flag(value: Any, what: str) -> None:
    if not isinstance(value, bool):
        raise ConfigError(f"{what}: got {describe(value)}; allowed: True or False")


# The probe: start XLA's CPU backend (which parses XLA_FLAGS) in a subprocess.
_PROBE = "import jax; jax.devices('cpu')"
_PROBE_TIMEOUT = 120
_ACCEPTED: set[str] = set()  # XLA_FLAGS values the probe already passed in this process


def check_xla_flags(env: Mapping[str, str] | None = None) -> None:
    """Refuse (ConfigError) ``XLA_FLAGS`` that XLA rejects, before anything is locked.

    XLA parses them when its first backend starts and, on one it does not know, ends the
    process at once (exit 1, no Python handler runs). So when ``XLA_FLAGS`` is set, a short
    subprocess starts the CPU backend first (about 2 s); without it, nothing is done.
    """
    env = dict(os.environ if env is None else env)
    flags = env.get("XLA_FLAGS", "").strip()
    if not flags or flags in _ACCEPTED:
        return
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE],
            env={**env, "JAX_PLATFORMS": "cpu"},
            capture_output=True,
            text=True,
            timeout=_PROBE_TIMEOUT,
            cwd=Path(__file__).resolve().parents[1],
        )
    except (OSError, subprocess.TimeoutExpired):
        return  # the check itself could not run: XLA will say what it thinks
    if proc.returncode == 0:
        _ACCEPTED.add(flags)
        return
    said = [line for line in proc.stderr.splitlines() if "XLA_FLAGS" in line or "flag" in line]
    reason = (said[-1].split("] ", 1)[-1] if said else proc.stderr.strip()[-200:])[:200]
    raise ConfigError(
        f"XLA_FLAGS: XLA refuses {describe(flags)} ({reason or f'exit {proc.returncode}'}); "
        "unset XLA_FLAGS or correct it"
    )

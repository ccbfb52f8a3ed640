"""Where a result came from: the versions, the machine, the commit and the config's hash.

An analysis result carries this in its ``to_dict()["provenance"]`` (a sweep's manifest.json
has the same facts as top-level keys), so that a report or a paper's methods section can say
what produced a number without the session that ran it.
"""

from __future__ import annotations

import platform
import subprocess
import sys
from pathlib import Path

from fpijax._version import __version__
from fpijax.config._hash import config_hash


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo on Linux; ``platform.processor()`` elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def source_commit() -> str | None:
    """The git commit of the fpijax source that runs, with ``-dirty`` if it has uncommitted
    changes; None where the package is not in a git checkout (an installed wheel)."""
    root = Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                "fpijax"], capture_output=True, text=True, timeout=5).stdout
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("-dirty" if dirty.strip() else "")


def provenance(config, **timings) -> dict:
    """The facts that reproduce a result.

    **Arguments:**

    - `config`: the :class:`~fpijax.Config` that was run.
    - `**timings`: seconds to record (``wall_seconds=…``, ``compile_seconds=…``).

    **Returns:**

    A dict: ``versions`` (fpijax, jax, numpy, python), ``cpu``, ``platform``, ``device``,
    ``commit`` (None outside a git checkout), ``config_hash`` and the timings.
    """
    import jax
    import numpy as np

    return {
        "versions": {"fpijax": __version__, "jax": jax.__version__, "numpy": np.__version__,
                     "python": sys.version.split()[0]},
        "cpu": cpu_model(),
        "platform": platform.platform(),
        "device": str(jax.devices()[0]),
        "commit": source_commit(),
        "config_hash": config_hash(config),
        **timings,
    }

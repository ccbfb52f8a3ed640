"""docs/examples/user_nominal.py, loaded once per process (a second load would declare its
nominals again under taken names, which the registry refuses)."""

import functools
import runpy
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "user_nominal.py"


@functools.cache
def example() -> dict:
    """The example's namespace (its main() not run)."""
    return runpy.run_path(str(EXAMPLE), run_name="user_nominal_example")

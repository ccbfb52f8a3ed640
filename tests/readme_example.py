"""The README's "Bring your own plant" block, extracted and run (so the example is tested)."""

import contextlib
import functools
import io
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def example_source() -> str:
    text = README.read_text()
    marker = text.index("<!-- example-plant")
    block = re.search(r"```python\n(.*?)```", text[marker:], re.S)
    return block.group(1)


@functools.cache
def run_example() -> tuple[dict, str]:
    """Execute the block once; returns (its namespace, what it printed)."""
    namespace: dict = {}
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(example_source(), str(README), "exec"), namespace)
    return namespace, out.getvalue()


def example_plant():
    return run_example()[0]["pendulum"]

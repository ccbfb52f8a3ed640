"""The README's Python blocks, each found by its marker comment (``<!-- example-NAME``) and
run in a fresh interpreter: a block declares a law or nominal under a name that another test
module's example also declares, and one name means one declaration per process."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
RESULT = "README-BLOCK-RESULT "  # the line the epilogue prints its JSON on


def block(name: str) -> str:
    """The source of the first ```python block after ``<!-- example-<name>``."""
    text = README.read_text()
    marker = text.index(f"<!-- example-{name}")
    return re.search(r"```python\n(.*?)```", text[marker:], re.S).group(1)


def run_block(name: str, epilogue: str = "", timeout: float = 300.0) -> tuple[str, dict]:
    """(what the block printed, the JSON the epilogue passed to ``report``), the block and
    then ``epilogue`` executed in one namespace of a fresh Python."""
    driver = (
        "import json, sys\n"
        "def report(**kw):\n"
        f"    print({RESULT!r} + json.dumps(kw))\n"
        "src, epi = sys.stdin.read().split('\\0')\n"
        "ns = {'report': report}\n"
        "exec(compile(src, 'README.md', 'exec'), ns)\n"
        "exec(compile(epi, 'epilogue', 'exec'), ns)\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    done = subprocess.run([sys.executable, "-c", driver], input=block(name) + "\0" + epilogue,
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    printed, result = [], {}
    for line in done.stdout.splitlines():
        if line.startswith(RESULT):
            result = json.loads(line[len(RESULT):])
        else:
            printed.append(line)
    return "\n".join(printed), result


def promised(name: str) -> list[str]:
    """The numbers the block's ``print(...)  # <numbers> ...`` comment says it prints."""
    comment = re.search(r"^print\(.*?\)\s*#\s*(.*)$", block(name), re.M | re.S)
    assert comment, f"no '# <numbers>' comment after the print of block {name!r}"
    return re.match(r"\[?((?:[-+0-9.e]+\s*)+)", comment.group(1)).group(1).split()


def printed_numbers(printed: str) -> list[str]:
    return re.findall(r"[-+]?\d[0-9.e+-]*", printed)

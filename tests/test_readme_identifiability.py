"""The README's "Can I learn it?" section is what its commands print: the combined tables of
`fpijax rank --identifiability` for two_mass and bergman (sd, worst partner, learnable, band
per row, read from the command's rank.json), and the duffing design's before and after (read
from its design.json)."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def section(marker: str) -> str:
    """The README's text between ``<!-- NAME -->`` and ``<!-- /NAME -->``."""
    text = README.read_text()
    return text[text.index(f"<!-- {marker} -->"):text.index(f"<!-- /{marker} -->")]


def command(marker: str) -> list[str]:
    """The ``fpijax ...`` command line of the section's bash block."""
    block = re.search(r"```bash\n(.*?)```", section(marker), re.S).group(1)
    line = " ".join(x.strip().rstrip("\\") for x in block.split("#")[0].splitlines())
    return line.split()


def run(argv: list[str], out: Path) -> None:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    assert argv[0] == "fpijax"
    done = subprocess.run([sys.executable, "-m", "fpijax.cli", *argv[1:], "--out", str(out)],
                          capture_output=True, text=True, cwd=ROOT, env=env, timeout=3000)
    assert done.returncode == 0, done.stderr[-3000:]


def sd_text(sd) -> str:
    return "∞" if sd == "inf" else f"{100 * sd:.3g} %"


def table_rows(text: str) -> dict[str, list[str]]:
    """{parameter: cells} of the Markdown table in ``text`` (header and rule skipped)."""
    rows = {}
    for line in text.splitlines():
        if line.startswith("| ") and not line.startswith("| parameter") and "---" not in line:
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[0]] = cells
    return rows


@pytest.mark.slow
@pytest.mark.parametrize("marker", ["learn-two_mass", "learn-bergman"])
def test_combined_tables_are_the_commands_output(marker, tmp_path):
    run(command(marker), tmp_path / "r")
    data = json.loads((tmp_path / "r" / "rank.json").read_text())
    cols = data["identifiability"]["columns"]
    rows = table_rows(section(marker))
    assert len(rows) == len(data["rows"])
    for row in data["rows"]:
        name = row["parameter"].split(".", 1)[1]
        cells, c = rows[name], cols[row["parameter"]]
        assert cells[1] == (f"{row['E10']:.3g}" if row["E10"] is not None else "—"), name
        assert cells[2] == row["band"], name
        assert cells[3] == ("—" if c["sd"] is None else sd_text(c["sd"])), name
        partner = (f"{c['partner'].split('.', 1)[1]} ({c['partner_gamma']:.3g})"
                   if c["partner"] else "—")
        assert cells[4] == partner, name
        assert cells[5] == {None: "—", True: "yes", False: "no"}[c["learnable"]], name


@pytest.mark.slow
def test_design_example_is_the_commands_output(tmp_path):
    marker = "learn-design"
    run(command(marker), tmp_path / "d")
    data = json.loads((tmp_path / "d" / "design.json").read_text())
    text = section(marker)
    (key,) = data["for"]
    promised = {
        "before": re.search(r"sd of k3 (\S+) %", text).group(1),
        "after": re.search(r"sd of k3 \S+ % → (\S+) %", text).group(1),
        "amplitude": re.search(r"amplitude \S+ → (\S+) m", text).group(1),
    }
    assert promised["before"] == f"{100 * data['sd_before'][key]:.3g}"
    assert promised["after"] == f"{100 * data['sd_after'][key]:.3g}"
    assert promised["amplitude"] == f"{data['chosen']['nominal.amplitude']:.3g}"
    assert math.isfinite(data["sd_after"][key]) and data["feasible"]

"""A result as one self-contained HTML page: the answer first, then its figures, statuses,
config and provenance.

Generic over the result protocol: the page is built from ``table()`` (the text with its
bands and sentences), ``to_dict()`` (the config, footnotes, statuses and provenance it
carries), ``markdown()`` where the result has one (its table becomes the page's table) and
the PNG figures of its directory. A new result class needs no code here.
"""

from __future__ import annotations

import base64
import datetime
import json
import struct
from collections import Counter
from pathlib import Path

from fpijax._version import __version__
from fpijax.report._template import STYLE, TEMPLATE

DATA_LIMIT = 300_000  # characters of to_dict() JSON shown inline; larger results point to files
# Keys of a sweep's manifest.json (or a result's to_dict()) that say how it was produced.
PROVENANCE_KEYS = ("versions", "cpu", "platform", "device", "device_count", "commit",
                   "config_hash", "compile_options", "points", "cycles", "runs",
                   "compile_seconds", "run_seconds", "wall_seconds", "plain_seconds",
                   "cycles_per_second", "process_count", "compile_cache")


def render(result, directory: str | Path | None = None) -> str:
    """The report page of ``result``.

    **Arguments:**

    - `result`: any fpijax result (``table()``, ``to_dict()``; ``markdown()`` if it has one).
    - `directory`: its result directory, whose top-level PNG figures are embedded and whose
      manifest.json (a sweep's) adds to the provenance. None: the figure of
      ``result.plot()`` is drawn and embedded instead.

    **Returns:**

    The HTML text: one file that references nothing outside itself.
    """
    import jinja2

    data = result.to_dict()
    directory = Path(directory) if directory is not None else None
    manifest = _manifest(directory)
    config = _config_dict(result, data)
    grid, notes = _grid(result)
    if not notes:
        notes = [str(n) for n in data.get("footnotes") or []]
    text = json.dumps(data, indent=1, allow_nan=False, default=str)
    page = {
        "title": _title(result, config),
        "description": (config.get("description") or "").strip(),
        "grid": grid,
        "notes": notes,
        "text": result.table(),
        "figures": _figures(result, directory),
        "statuses": _statuses(data, manifest),
        "config": _yaml(config),
        "provenance": _provenance(result, data, manifest, config),
        "data": text if len(text) <= DATA_LIMIT else "",
        "data_size": (f"{len(text):,} characters" if len(text) <= DATA_LIMIT else
                      f"the data ({len(text):,} characters of JSON) are too large to show "
                      "here: read them from the result directory's files"),
        "version": __version__,
        "written": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "source": str(directory) if directory is not None else "a result in memory",
        "style": STYLE,
    }
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    return env.from_string(TEMPLATE).render(**page)


def _title(result, config: dict) -> str:
    kind = getattr(result, "kind", None) or type(result).__name__.removesuffix("Result").lower()
    plant = (config.get("plant") or {}).get("type", "")
    plant = getattr(plant, "name", plant)
    name = config.get("name", "")
    preset = f", preset '{name}'" if name and name != plant else ""
    return f"fpijax {kind}: {plant or 'result'}{preset}"


def _config_dict(result, data: dict) -> dict:
    config = getattr(result, "config", None)
    if hasattr(config, "to_dict"):
        return config.to_dict()
    return dict(getattr(result, "config_dict", None) or data.get("config") or {})


def _yaml(config: dict) -> str:
    from fpijax._jsonio import json_ready
    from fpijax._yaml import dumps

    try:
        return dumps(json_ready(config))
    except Exception:  # noqa: BLE001 - a config holding an object (a Plant): as JSON
        return json.dumps(json_ready(config), indent=1, default=str)


def _grid(result) -> tuple[dict | None, list[str]]:
    """The result's Markdown table as header and cells, and the notes under it."""
    markdown = getattr(result, "markdown", None)
    if not callable(markdown):
        return None, []
    lines = markdown().splitlines()
    table = [ln for ln in lines if ln.startswith("|")]
    notes = [ln[2:] for ln in lines if ln.startswith("- ")]
    if len(table) < 2:
        return None, notes
    head, *rows = [_split(ln) for ln in (table[0], *table[2:])]
    numeric = [bool(rows) and all(_is_number(r[i]) for r in rows if i < len(r) and r[i])
               for i in range(len(head))]
    return {"head": head, "rows": rows, "numeric": numeric}, notes


def _split(line: str) -> list[str]:
    """A pipe-table row's cells (``\\|`` is a literal bar)."""
    cells = line.strip().strip("|").replace("\\|", "\0").split("|")
    return [c.strip().replace("\0", "|") for c in cells]


def _is_number(cell: str) -> bool:
    head = cell.split(" ")[0].rstrip("*")
    try:
        float(head)
    except ValueError:
        return head in ("-", "—", "skip", "div", "nostart", "fdiv")
    return True


def _figures(result, directory: Path | None) -> list[dict]:
    if directory is not None:
        images = [(p.name, p.read_bytes()) for p in sorted(directory.glob("*.png"))
                  if p.is_file() and not p.is_symlink()]
    else:
        images = [("figure", _drawn(result))]
    out = []
    for name, png in images:
        if png is None or png[:8] != b"\x89PNG\r\n\x1a\n":
            continue  # not a PNG: nothing a browser would decode
        width, height = struct.unpack(">II", png[16:24])
        out.append({"name": name, "data": base64.b64encode(png).decode("ascii"),
                    "width": width, "height": height})
    return out


def _drawn(result) -> bytes | None:
    """``result.plot()``'s figure as PNG bytes (None where the result has no figure)."""
    import io

    try:
        drawn = result.plot()
    except TypeError:  # no figure registered for this result class
        return None
    axes = drawn[0] if isinstance(drawn, (tuple, list)) else drawn
    fig = getattr(axes, "figure", axes)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=120)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return buffer.getvalue()


def _statuses(data: dict, manifest: dict) -> list[tuple[str, str]]:
    """Counts of every ``status`` the data holds, borderline rows and flagged points."""
    counts: Counter = Counter()

    def walk(obj):
        if isinstance(obj, dict):
            for key, value in obj.items():
                if key == "status" and isinstance(value, str):
                    counts[value] += 1
                else:
                    walk(value)
        elif isinstance(obj, list):
            for value in obj:
                walk(value)

    walk({k: v for k, v in data.items() if k != "config"})
    out = [("statuses", ", ".join(f"{k}: {v}" for k, v in counts.most_common()))] if counts else []
    rows = data.get("rows") if isinstance(data.get("rows"), list) else []
    marked = [r.get("parameter", "?") for r in rows if isinstance(r, dict) and r.get("borderline")]
    if marked:
        out.append(("borderline rows", ", ".join(marked)))
    for key in ("read_on", "diverged_points"):
        value = data.get(key, manifest.get(key))
        if value is not None:
            out.append((key, str(value)))
    return out


def _provenance(result, data: dict, manifest: dict, config: dict) -> list[tuple[str, str]]:
    facts: dict = {}
    for source in (data.get("provenance") or {}, manifest, data):
        for key in PROVENANCE_KEYS:
            if key in source and key not in facts and source[key] is not None:
                facts[key] = source[key]
    if "config_hash" not in facts and config:
        from fpijax.config._hash import config_hash

        facts["config_hash"] = config_hash(config)
    facts.setdefault("commit", "— (not a git checkout, or not recorded)")
    rows = []
    for key, value in facts.items():
        if isinstance(value, dict):
            rows += [(f"{key}.{k}", _fact(v)) for k, v in value.items()]
        else:
            rows.append((key, _fact(value)))
    return rows


def _fact(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _manifest(directory: Path | None) -> dict:
    """A sweep's manifest.json ({} where there is none or it cannot be read)."""
    if directory is None:
        return {}
    from fpijax.io._reading import entry_kind, read_file

    if entry_kind(directory, "manifest.json") != "file":
        return {}
    try:
        doc = json.loads(read_file(directory, "manifest.json", 256 << 20).decode("utf-8"))
    except (OSError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}

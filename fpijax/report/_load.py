"""Which result a directory holds, read back for a report.

Each kind of result directory is told by the file its writer always writes. A result class
that can be read back joins by one entry in :data:`KINDS` (its marker file and its class);
the class's reader (:func:`fpijax._result.reader`) does the reading. Runs and sweeps are
read by :func:`fpijax.io._results.load`.
"""

from __future__ import annotations

from pathlib import Path

from fpijax._errors import ResultsError
from fpijax._result import Result, read
from fpijax.analysis._rank import RankResult
from fpijax.io._reading import entry_kind
from fpijax.io._results import json_object, load

# marker file → the class whose reader reads that directory (runs and sweeps: load()).
KINDS: dict[str, type] = {
    "rank.json": RankResult,
}
LOADED_BY_LOAD = ("manifest.json", "summary.json")  # a sweep, a run
# marker files of results read back as recorded: their JSON holds the printed table too.
RECORDED = ("identifiability.json", "design.json")


class RecordedResult(Result):
    """A result read back from its JSON alone (no plug-in, no recomputation): ``table()`` is
    the text its command printed, ``to_dict()`` the JSON as written."""

    def __init__(self, data: dict, kind: str):
        self.data, self.kind = data, kind
        # the config as run: a design's own, an identifiability result's point
        self.config_dict = dict(data.get("config") or data.get("point") or {})

    def table(self) -> str:
        return str(self.data.get("table", ""))

    def to_dict(self) -> dict:
        return self.data


def _recorded(path: Path, marker: str) -> RecordedResult:
    # the checks load() makes of its own JSON files, within an analysis file's 64 MiB
    data = json_object(path, marker, 64 << 20)
    return RecordedResult(data, marker.removesuffix(".json"))


def load_result(path: str | Path):
    """The result a result directory holds.

    **Arguments:**

    - `path`: a directory written by ``fpijax sweep``, ``run`` or ``rank`` (or their
      ``save``), or by any result whose marker file :data:`KINDS` names.

    **Returns:**

    The result object (with ``table()`` and ``to_dict()``). A directory that holds none is a
    ResultsError naming what would be read.
    """
    path = Path(path)
    if not path.is_dir():
        what = "does not exist" if not path.exists() else "is not a directory"
        raise ResultsError(f"report: {path} {what}; allowed: a result directory")
    for marker, cls in KINDS.items():
        if entry_kind(path, marker) == "file":
            return read(cls, path)
    for marker in RECORDED:
        if entry_kind(path, marker) == "file":
            return _recorded(path, marker)
    if any(entry_kind(path, marker) == "file" for marker in LOADED_BY_LOAD):
        return load(path)
    markers = ", ".join([*LOADED_BY_LOAD, *KINDS, *RECORDED])
    raise ResultsError(
        f"report: {path} holds no result fpijax can read back (none of {markers}); "
        "allowed: a directory that fpijax sweep, run, rank, identifiability or design wrote"
    )

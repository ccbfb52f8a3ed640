"""Reports: a result as one self-contained HTML file to share (``fpijax report DIR``).

The layer above :mod:`fpijax.plots`: it takes results (or their directories) and their
figure files, never the engine. :func:`write_report` writes ``DIR/report.html``;
:func:`render` returns the page for a result in memory (both are in the package's facade as
``fpijax.write_report`` and ``fpijax.render_report``). The page embeds its figures (base64
PNG) and its style, and references nothing outside itself: no CDN, font, script or image
from elsewhere, so it opens offline and on a cluster. Its template is Jinja2's, autoescaped.
"""

from __future__ import annotations

from pathlib import Path

from fpijax.report._html import render as render
from fpijax.report._load import KINDS as KINDS
from fpijax.report._load import load_result as load_result

REPORT_FILE = "report.html"


def write_report(path: str | Path, result=None) -> Path:
    """Write ``path/report.html`` for the result in the directory ``path``.

    The answer first (the table, its bands and sentences, and the footnotes of its marks),
    then the figures of the directory, the statuses, the config as run, the provenance
    (versions, CPU, commit, config hash, times: what the result or the sweep's manifest
    recorded) and the result's data. The file is entered in the directory's listing, so a
    later ``--force`` of its writer removes it with the rest.

    **Arguments:**

    - `path`: a result directory (``fpijax sweep``, ``run`` or ``rank``, or ``save``).
    - `result`: the result it holds, if already in memory (default: read from ``path``).

    **Returns:**

    The path of report.html.
    """
    from fpijax.io._atomic import write_text
    from fpijax.io._claim import release
    from fpijax.io._directories import prepare_directory

    path = Path(path)
    result = load_result(path) if result is None else result
    page = render(result, path)  # before the claim: a failure leaves the directory as it was
    # resume: keep every file there; report.html joins the directory's listing.
    prepare_directory(path, False, command="report", resume=True, produces=(REPORT_FILE,))
    ok = False
    try:
        write_text(path / REPORT_FILE, page)
        ok = True
    finally:
        release(path, complete=ok)
    return path / REPORT_FILE

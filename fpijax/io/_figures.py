"""Writing figures into a result directory, where a figure never takes results down.

Why: figures are drawn after the results are computed and written; a plotting failure (a
value matplotlib cannot place, a missing backend) must cost the figure, not the results.
Each figure is written atomically (:mod:`fpijax.io._atomic`) and closed after, so a long
session does not keep every figure in memory. io sits below ``fpijax.plots``, so figures
are closed with matplotlib directly.
"""

from __future__ import annotations

import io
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from fpijax._errors import FiguresWarning, clip
from fpijax.io._atomic import write_bytes


def write_figure(path: Path, fig) -> None:
    """Write the matplotlib figure ``fig`` to ``path`` atomically, in the format its suffix
    names, at 120 dpi."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format=path.suffix.lstrip("."), dpi=120)
    write_bytes(path, buffer.getvalue())


def write_figures(out: Path, make: Callable[[], Mapping[str, Any]]) -> list[str]:
    """Draw figures with ``make()`` and write each as ``out/<name>.png``.

    Figures never take results down with them: a figure that cannot be drawn or written is
    a :class:`~fpijax._errors.FiguresWarning`, and the others are still written.

    **Arguments:**

    - `out`: the result directory.
    - `make`: returns the figures to write, name → matplotlib Figure.

    **Returns:**

    The names written.
    """
    try:
        figures = make()
    except Exception as exc:  # noqa: BLE001 - any plotting failure is only a warning
        warnings.warn(
            f"figures not drawn ({type(exc).__name__}: {short_message(exc)}); the results in {out} "
            "are complete",
            FiguresWarning,
            stacklevel=2,
        )
        return []
    written = []
    for name, fig in figures.items():
        try:
            write_figure(Path(out) / f"{name}.png", fig)
            written.append(name)
        except Exception as exc:  # noqa: BLE001
            warnings.warn(
                f"figure {name}.png not written ({type(exc).__name__}: {short_message(exc)}); "
                f"the results in {out} are complete",
                FiguresWarning,
                stacklevel=2,
            )
        finally:
            try:
                import matplotlib.pyplot as plt

                plt.close(fig)
            except Exception:  # noqa: BLE001
                pass
    return written


def short_message(exc: BaseException, limit: int = 300) -> str:
    """An exception's message on one line, clipped to ``limit`` characters."""
    return clip(str(exc).replace("\n", " "), limit)

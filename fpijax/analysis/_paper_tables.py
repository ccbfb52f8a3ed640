"""Tables for papers: one table of cells rendered as Markdown or as LaTeX (booktabs), with
its footnotes under it in both.

A result builds a :class:`PaperTable` (its header, its cells and a note for every mark its
cells use) and renders it with :func:`markdown` or :func:`latex`, so that the two formats
can never disagree on a number or forget a footnote. Nothing here knows a result.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field


@dataclass
class Column:
    """A column: its header as plain text (Markdown) and as LaTeX, and its alignment."""

    text: str
    tex: str = ""  # LaTeX header; "" means the escaped text
    align: str = "l"  # "l", "r" or "c"


@dataclass
class PaperTable:
    """Cells and their notes.

    - `columns`: the :class:`Column` list.
    - `rows`: the body, one list of plain-text cells per row.
    - `groups`: headers spanning columns, ``(text, tex, first, last)`` (0-based, inclusive),
      drawn above the column headers (``\\cmidrule`` under them in LaTeX).
    - `notes`: the footnotes, one sentence each (a mark and what it means).
    - `caption`: the LaTeX caption ("" for none).
    - `label`: the LaTeX label ("" for none).
    """

    columns: list[Column]
    rows: list[list[str]]
    groups: list[tuple[str, str, int, int]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    caption: str = ""
    label: str = ""


def markdown(table: PaperTable) -> str:
    """A pipe table, a group's name prefixed to each of its column headers, then the notes
    as a list under it.

    **Arguments:**

    - `table`: the :class:`PaperTable`.

    **Returns:**

    The Markdown text (no trailing newline).
    """
    head = [c.text for c in table.columns]
    for text, _, first, last in table.groups:
        for i in range(first, last + 1):
            head[i] = f"{text} {head[i]}"
    rule = {"l": "---", "r": "--:", "c": ":-:"}
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join(rule[c.align] for c in table.columns) + "|"]
    lines += ["| " + " | ".join(_pipe(c) for c in row) + " |" for row in table.rows]
    if table.notes:
        lines += ["", *[f"- {note}" for note in table.notes]]
    return "\n".join(lines)


def latex(table: PaperTable) -> str:
    """A ``table`` float with a booktabs ``tabular`` (``\\toprule``, ``\\midrule``,
    ``\\bottomrule``; ``\\usepackage{booktabs}`` in the preamble), the notes in
    ``\\footnotesize`` under it.

    **Arguments:**

    - `table`: the :class:`PaperTable`.

    **Returns:**

    The LaTeX source (no trailing newline).
    """
    n = len(table.columns)
    lines = [r"\begin{table}[htbp]", r"\centering"]
    if table.caption:
        lines.append(rf"\caption{{{tex(table.caption)}}}")
    if table.label:
        lines.append(rf"\label{{{table.label}}}")
    lines += [rf"\begin{{tabular}}{{{''.join(c.align for c in table.columns)}}}", r"\toprule"]
    if table.groups:
        cells, rules, at = [], [], 0
        for text, tex_text, first, last in sorted(table.groups, key=lambda g: g[2]):
            cells += [""] * (first - at)
            cells.append(rf"\multicolumn{{{last - first + 1}}}{{c}}{{{tex_text or tex(text)}}}")
            rules.append(rf"\cmidrule(lr){{{first + 1}-{last + 1}}}")
            at = last + 1
        cells += [""] * (n - at)
        lines += [" & ".join(cells) + r" \\", " ".join(rules)]
    lines.append(" & ".join(c.tex or tex(c.text) for c in table.columns) + r" \\")
    lines.append(r"\midrule")
    lines += [" & ".join(tex(c) for c in row) + r" \\" for row in table.rows]
    lines += [r"\bottomrule", r"\end{tabular}"]
    if table.notes:
        lines += [r"\par\smallskip", r"\begin{minipage}{\linewidth}\footnotesize"]
        lines += [tex(note) + r"\par" for note in table.notes]
        lines.append(r"\end{minipage}")
    lines.append(r"\end{table}")
    return "\n".join(lines)


# Characters LaTeX treats specially, and the Unicode the tables use, in text mode.
_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#",
            "_": r"\_", "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}",
            "^": r"\textasciicircum{}", "±": r"$\pm$", "∞": r"$^{\infty}$", "−": r"$-$",
            "σ": r"$\sigma$", "≥": r"$\geq$", "≤": r"$\leq$", "×": r"$\times$",
            "µ": r"$\mu$", "Δ": r"$\Delta$", "λ": r"$\lambda$", "τ": r"$\tau$", "|": r"$|$",
            "<": r"$<$", ">": r"$>$", "·": r"$\cdot$"}


def tex(text: str) -> str:
    """``text`` as LaTeX text: specials escaped, ``^3`` as a superscript, the tables' Greek
    and signs in math mode.

    **Arguments:**

    - `text`: plain text.

    **Returns:**

    LaTeX source that typesets it.
    """
    parts = re.split(r"(\^-?\d+|σ_d|σ_q)", str(text))
    out = []
    for i, part in enumerate(parts):
        if part in ("σ_d", "σ_q"):
            out.append(rf"$\sigma_{part[-1]}$")
        elif i % 2:  # a power such as ^3 or ^-1 in a unit
            out.append(rf"\textsuperscript{{{part[1:].replace('-', '−')}}}"
                       .replace("−", r"$-$"))
        else:
            out.append("".join(_SPECIAL.get(ch, ch) for ch in part))
    return "".join(out)


def _pipe(text: str) -> str:
    """A cell's text safe inside a Markdown pipe table."""
    return str(text).replace("|", r"\|")

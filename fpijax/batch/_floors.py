"""What the points of a sweep and their exact-model floors share (docs/method.md): running each
distinct configuration once, and the ratios over each point's own floor."""

from __future__ import annotations

import numpy as np

from fpijax._names import RATIO_NAMES


def distinct_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct rows of a table, bit for bit, so that each configuration runs once.

    **Arguments:**

    - ``rows``: an array of shape (N, K), one configuration per row.

    **Returns:**

    ``(distinct, where)``: the distinct rows (float64) in order of first appearance, and for
    every row its index in ``distinct`` (shape (N,)).
    """
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    bits = rows.view(np.dtype((np.void, rows.itemsize * rows.shape[1]))).reshape(-1)
    _, first, inverse = np.unique(bits, return_index=True, return_inverse=True)
    order = np.argsort(first)  # first appearances, in row order
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return rows[first[order]], rank[inverse.reshape(-1)]


def add_floor_ratios(out: dict, floor_summary: dict, floor_of: np.ndarray) -> None:
    """Add the significance ratios to the points' summaries, in place.

    **Arguments:**

    - ``out``: the points' summaries; ``sigma_d_ratio``, ``sigma_q_ratio`` and
      ``floor_diverged`` are set in it.
    - ``floor_summary``: the summaries of the floor runs.
    - ``floor_of``: for point i, the index of its floor run in ``floor_summary``.

    The ratio of point i is its σ over that of run ``floor_of[i]``; NaN where that floor
    diverged.
    """
    floor_diverged = np.asarray(floor_summary["diverged"])[floor_of]
    for name, metric in zip(RATIO_NAMES, ("sigma_d_max", "sigma_q_max")):
        below = np.asarray(floor_summary[metric])[floor_of]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = out[metric] / below
        out[name] = np.where(floor_diverged, np.nan, ratio)
    out["floor_diverged"] = floor_diverged

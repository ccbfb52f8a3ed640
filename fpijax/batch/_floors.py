"""What the points of a sweep and their exact-model floors share (SPEC §8): running each
distinct configuration once, and the ratios over each point's own floor."""

from __future__ import annotations

import numpy as np

from fpijax._names import RATIO_NAMES


def distinct_rows(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distinct, where): the distinct rows of ``rows`` (bit for bit) in order of first
    appearance, and for every row its index in ``distinct``."""
    rows = np.ascontiguousarray(rows, dtype=np.float64)
    bits = rows.view(np.dtype((np.void, rows.itemsize * rows.shape[1]))).reshape(-1)
    _, first, inverse = np.unique(bits, return_index=True, return_inverse=True)
    order = np.argsort(first)  # first appearances, in row order
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return rows[first[order]], rank[inverse.reshape(-1)]


def add_floor_ratios(out: dict, floor_summary: dict, floor_of: np.ndarray) -> None:
    """Set ``out``'s sigma_d_ratio, sigma_q_ratio and floor_diverged, point i over floor run
    ``floor_of[i]`` of ``floor_summary``; NaN where that floor diverged."""
    floor_diverged = np.asarray(floor_summary["diverged"])[floor_of]
    for name, metric in zip(RATIO_NAMES, ("sigma_d_max", "sigma_q_max")):
        below = np.asarray(floor_summary[metric])[floor_of]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = out[metric] / below
        out[name] = np.where(floor_diverged, np.nan, ratio)
    out["floor_diverged"] = floor_diverged

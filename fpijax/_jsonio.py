"""What the result writers of the analyses share: JSON-ready values and figure clean-up.

No JAX import, and matplotlib only inside :func:`close_figure`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def json_default(obj: Any) -> Any:
    """``json.dumps``'s ``default=``: a NumPy scalar as its Python value, an array as a list
    (TypeError for anything else, as json would raise)."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def json_ready(obj: Any) -> Any:
    """A value that ``json.dumps(..., allow_nan=False)`` accepts.

    **Arguments:**

    - `obj`: any nest of mappings, lists, tuples, NumPy arrays and scalars.

    **Returns:**

    ``obj`` with NumPy scalars and arrays made Python values, tuples made lists and
    NaN/±inf made None, recursively.
    """
    if isinstance(obj, Mapping):
        return {k: json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def close_figure(fig) -> None:
    """Release a matplotlib figure once it is written (pyplot keeps every open one)."""
    import matplotlib.pyplot as plt

    plt.close(fig)

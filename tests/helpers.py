"""Small shared helpers for the tests."""

from fpijax._params import from_config
from fpijax.config._load import load_config


def params_for(**overrides):
    """(RunParams, Static) of the paper preset with dotted-key overrides."""
    return from_config(load_config({}, overrides))


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


def fake_distribution(site, module: str, source: str, entry_points: str) -> None:
    """Lay out an installed distribution in folder ``site``: ``module``.py holding ``source``
    and a ``.dist-info`` whose entry_points.txt is ``entry_points`` (what pip would write)."""
    (site / f"{module}.py").write_text(source)
    info = site / f"{module}-0.1.dist-info"
    info.mkdir()
    name = module.replace("_", "-")
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(entry_points)


def assert_drawn(path, min_ink: float = 0.01, min_colours: int = 3) -> None:
    """Assert that a PNG file decodes to a drawing: more than ``min_ink`` of its pixels
    differ from its background (its most common colour) and it holds at least
    ``min_colours`` distinct colours (axes, text and curves), whatever its byte size."""
    import matplotlib.image
    import numpy as np

    pixels = matplotlib.image.imread(path)  # raises on a file that is no PNG
    assert pixels.ndim == 3 and min(pixels.shape[:2]) > 50, pixels.shape
    flat = pixels.reshape(-1, pixels.shape[-1])
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    ink = 1.0 - counts.max() / len(flat)
    assert ink > min_ink and len(colours) >= min_colours, (path, ink, len(colours))

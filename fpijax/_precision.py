"""float64 for the entry points. Library modules never flip it at import."""

from __future__ import annotations


def enable_x64() -> None:
    """Turn on 64-bit floats: the significance metrics are tiny angles."""
    import jax

    if not jax.config.jax_enable_x64:
        jax.config.update("jax_enable_x64", True)

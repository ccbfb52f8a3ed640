"""Where a sweep is 'exact': the approximate model's value of a swept key (one definition,
for the sweep's base point, its manifest, rank's steps and the maps' reference marks)."""

from __future__ import annotations

from fpijax.config._config import Config


def model_value(config: Config, key: str) -> float:
    """The approximate model's value of a swept key: where the sweep is 'exact'.

    **Arguments:**

    - ``config``: the configuration.
    - ``key``: a dotted key such as ``plant.m2``.

    **Returns:**

    For ``plant.X``, ``model.X`` (0 for a plant-only parameter, which the model form lacks);
    for any other key, the config's own value (the first of a list).
    """
    section, name = key.split(".", 1)
    if section == "plant":
        return float(config.model[name]) if name in config.model else 0.0
    value = config.get(key)
    return float(value[0]) if isinstance(value, (list, tuple)) else float(value)

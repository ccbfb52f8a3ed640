"""The config of a result whose plug-ins are not in this process: what the result recorded.

Why: a result directory must be readable where the plant, law, kinematic design or nominal
that produced it is not installed (a colleague's laptop, an archive). Its summaries,
coordinates, units and provenance are all on disk; only a re-run needs the code. So
:func:`fpijax.load` returns such a result with a :class:`RecordedConfig`: the config
mapping as written (a ``dict``), with the units the result recorded. Re-running it
(``fpijax.run(result.config)``, trace points) reads it as a config again, and the refusal
names the declaration that is missing.
"""

from __future__ import annotations

import re
from collections.abc import Mapping


def missing_plugins(raw: Mapping) -> list[str]:
    """The declarations ``raw`` (a config mapping) names that this process does not know,
    as ``"controller.law 'my_rfpt'"``; [] when every one is known."""
    from fpijax.kinematics import kinematic_names
    from fpijax.laws import law_names
    from fpijax.nominals import nominal_kinds
    from fpijax.plants import plant_types

    missing = []
    for section, key, names in (("plant", "type", plant_types), ("model", "type", plant_types),
                                ("controller", "law", law_names),
                                ("controller", "kinematic", kinematic_names),
                                ("nominal", "kind", nominal_kinds)):
        value = raw.get(section, {}).get(key) if isinstance(raw.get(section), Mapping) else None
        if isinstance(value, str) and value not in names():
            missing.append(f"{section}.{key} {value[:80]!r}")
    return missing


class RecordedPlant:
    """A plant known only by what a result recorded: its name and its output, input and
    time units (read back from the units of error_max, force_max and t_diverged)."""

    states: tuple = ()

    def __init__(self, name: str, units: Mapping[str, str]):
        self.name = name
        self._units = {k: ("" if v == "1" else str(v)) for k, v in units.items()}
        match = re.search(r"\^(\d+)$", self._units.get("mismatch_max", ""))
        self.order = int(match[1]) if match else 1

    def unit(self, symbol: str) -> str:
        which = {"y": "error_max", "u": "force_max", "t": "t_diverged"}.get(symbol, symbol)
        return self._units.get(which, "")

    def __repr__(self) -> str:
        return f"RecordedPlant({self.name!r}, not in this process)"


class RecordedConfig(dict):
    """A result's config mapping as written, for a result whose plug-ins are missing:
    ``name``, ``plant_type`` (a :class:`RecordedPlant`), ``unit(key)`` and ``to_dict()``
    answer from what the result recorded; ``missing`` names what this process lacks."""

    def __init__(self, raw: Mapping, units: Mapping[str, str], missing: list[str]):
        super().__init__(raw)
        self.units, self.missing, self.keys_ = dict(units), list(missing), {}
        plant = raw.get("plant") if isinstance(raw.get("plant"), Mapping) else {}
        self.plant_type = RecordedPlant(str(plant.get("type", "?")), units)

    @property
    def name(self) -> str:
        return str(self.get("name", "?"))

    def unit(self, key: str) -> str:
        unit = self.units.get(key, "")
        return "" if unit == "1" else unit

    def to_dict(self) -> dict:
        return dict(self)

    def __reduce__(self):
        return (RecordedConfig, (dict(self), self.units, self.missing))

"""The validated configuration: :class:`Config`, one read-only :class:`Section` per part.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from fpijax._errors import ConfigError
from fpijax._kinematic import Kinematic
from fpijax._law import Law
from fpijax._nominal import Nominal
from fpijax._plant import Plant
from fpijax._yaml import MAX_DEPTH
from fpijax.config._schema import RESERVED, SECTIONS, KeySpec
from fpijax.kinematics import get_kinematic
from fpijax.laws import get_law
from fpijax.nominals import get_nominal
from fpijax.plants import get_plant

# --------------------------------------------------------------------------------------
# Sections and the Config.
# --------------------------------------------------------------------------------------


class Section(Mapping):
    """An immutable section of a config: a mapping with attribute access (``cfg.plant.m2``)."""

    def __init__(self, values: Mapping[str, Any]):
        object.__setattr__(self, "_values", dict(values))

    def __getitem__(self, key):
        return self._values[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __getattr__(self, name):
        # Only keys: ``_values`` itself, before __init__ set it (pickle, copy), is missing.
        values = self.__dict__.get("_values")
        if values is None or name not in values:
            raise AttributeError(name)
        return values[name]

    def __reduce__(self):
        return (Section, (self._values,))

    def __setattr__(self, name, value):
        raise AttributeError(
            "config sections are immutable; use fpijax.load_config(config, {key: value})"
        )

    def __repr__(self) -> str:
        return f"Section({self._values!r})"

    def __eq__(self, other):
        return isinstance(other, Mapping) and dict(self) == dict(other)

    def __hash__(self):
        return hash(repr(self))


@dataclass(frozen=True)
class Config:
    """One fully resolved configuration. ``sweep``/``identify``/``gsa`` are raw mappings."""

    name: str
    description: str
    plant: Section
    model: Section
    nominal: Section
    controller: Section
    simulation: Section
    initial: Section
    sweep: Mapping | None = None
    identify: Mapping | None = None
    gsa: Mapping | None = None
    identifiability: Mapping | None = None  # fpijax identifiability's settings
    design: Mapping | None = None  # fpijax design's settings
    keys: Mapping[str, KeySpec] = field(default_factory=dict, repr=False, compare=False)

    @property
    def plant_type(self) -> Plant:
        """The :class:`~fpijax.Plant` declaration named by ``plant.type``."""
        return get_plant(self.plant["type"])

    @property
    def model_type(self) -> Plant:
        """The declaration named by ``model.type`` (a model form, docs/method.md; default
        ``plant.type``)."""
        return get_plant(self.model.get("type", self.plant["type"]))

    @property
    def law(self) -> Law:
        """The :class:`~fpijax.Law` declaration named by ``controller.law``."""
        return get_law(self.controller["law"])

    @property
    def kinematic(self) -> Kinematic:
        """The :class:`~fpijax.Kinematic` declaration named by ``controller.kinematic``."""
        return get_kinematic(self.controller["kinematic"])

    @property
    def nominal_kind(self) -> Nominal:
        """The :class:`~fpijax.Nominal` declaration named by ``nominal.kind``."""
        return get_nominal(self.nominal["kind"])

    @property
    def n_cycles(self) -> int:
        """N = round(t_end / dt)."""
        return int(round(self.simulation.t_end / self.simulation.dt))

    def get(self, key: str) -> Any:
        """Value of a dotted key such as ``plant.m2``."""
        section, _, name = key.partition(".")
        return getattr(self, section)[name]

    def unit(self, key: str) -> str:
        spec = self.keys.get(key)
        return spec.unit if spec is not None else ""


    def __reduce__(self):
        """Pickled with the declarations it names that fpijax does not ship (by value where
        they are not importable), so another process reads it as this one does."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        return (_rebuild, (fields, _user_declarations(self)))

    def to_dict(self) -> dict:
        """Every key with its value: what ``config.yaml`` holds."""
        out: dict[str, Any] = {"name": self.name, "description": self.description}
        for section in SECTIONS:
            out[section] = dict(getattr(self, section))
        for section in RESERVED:
            if getattr(self, section) is not None:
                out[section] = plain(getattr(self, section))
        return out


def _user_declarations(config) -> tuple:
    from fpijax.config._register import is_builtin

    decls = []
    for name in ("plant_type", "model_type", "nominal_kind", "law", "kinematic"):
        try:
            decl = getattr(config, name)
        except (KeyError, ConfigError):  # a name no longer known here: it travels as a name
            continue
        if not is_builtin(decl) and decl not in decls:
            decls.append(decl)
    return tuple(decls)


def _rebuild(fields: dict, declarations: tuple) -> Config:
    """A pickled Config: its declarations registered first (the same content is the one
    already there, fpijax/_registry.py)."""
    from fpijax.config._register import register

    for decl in declarations:
        register(decl)
    return Config(**fields)


def plain(obj, depth: int = 0):
    """Plain dicts and lists (a deep copy); ConfigError past MAX_DEPTH (or a cycle)."""
    if depth > MAX_DEPTH:
        raise ConfigError(
            f"config: nested deeper than {MAX_DEPTH} levels (or a structure that contains "
            "itself); a config needs a handful"
        )
    if isinstance(obj, Mapping):
        return {k: plain(v, depth + 1) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v, depth + 1) for v in obj]
    return obj

"""A raw mapping (parsed YAML or a dict) into a :class:`Config`: the declarations are resolved
first (``plant.type``, ``model.type``, ``nominal.kind``, ``controller.law``,
``controller.kinematic``), then every section is checked against the schema they give.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from fpijax._errors import ConfigError, describe, key_text
from fpijax._form import form_problem
from fpijax._kinematic import Kinematic
from fpijax._law import Law
from fpijax._nominal import Nominal
from fpijax._plant import Plant
from fpijax.config._coerce import coerce
from fpijax.config._config import Config, Section, plain
from fpijax.config._points import check_consistency
from fpijax.config._register import register as register_declaration
from fpijax.config._schema import (
    DEFAULT_LAW,
    DEFAULT_PLANT,
    MAX_NAME,
    REQUIRED,
    RESERVED,
    SECTIONS,
    KeySpec,
    schema,
)
from fpijax.kinematics import DEFAULT as DEFAULT_KINEMATIC
from fpijax.kinematics import get_kinematic, kinematic_names
from fpijax.laws import get_law, law_names
from fpijax.nominals import NOMINALS, get_nominal, nominal_kinds
from fpijax.plants import PLANTS, get_plant, plant_types


def _section_mapping(name: str, raw: Any) -> Mapping:
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{name}: got {describe(raw)}; allowed: a mapping of keys to values")
    return raw


def resolve_plant(raw_plant: Mapping, key: str = "plant.type") -> Plant:
    name = raw_plant.get("type", DEFAULT_PLANT)
    if isinstance(name, Plant):  # the Python API may pass a declaration itself
        try:
            return PLANTS.register(name)
        except ValueError as exc:
            raise ConfigError(f"{key}: {exc}") from None
    if not isinstance(name, str):
        raise ConfigError(f"{key}: got {describe(name)}; allowed: a string naming a plant")
    try:
        return get_plant(name)
    except KeyError:
        raise ConfigError(
            f"{key}: got {describe(name)}{did_you_mean(name, plant_types())}; allowed: one of "
            + ", ".join(repr(t) for t in plant_types())
            + " (installed packages add plants under the entry-point group 'fpijax.plants')"
        ) from None


def model_types(plant: Plant) -> list[str]:
    """The plant types that can be ``plant``'s model (a model form): the same input and output
    count, the same relative order, and states the plant has.

    **Arguments:**

    - ``plant``: the exact plant's declaration.

    **Returns:**

    Their names, ``plant``'s own first (a declaration that fails to load is left out).
    """
    fits = [plant.name]
    for name in plant_types():
        if name == plant.name:
            continue
        try:
            if not form_problem(plant, get_plant(name)):
                fits.append(name)
        except Exception:  # an installed plant that fails to load models nothing
            continue
    return fits


def _resolve_model(plant: Plant, raw_model: Mapping) -> Plant:
    """The ``model.type`` declaration, refused (naming it) where it cannot model ``plant``."""
    name = raw_model.get("type", plant.name)
    if name == plant.name or name is plant:
        return plant
    if isinstance(name, str) and name not in plant_types():
        fits = model_types(plant)  # only the types that could model it, not every plant type
        raise ConfigError(
            f"model.type: got {describe(name)}{did_you_mean(name, fits)}; allowed: one of "
            + ", ".join(repr(t) for t in fits)
            + f" (the plant types that can model plant.type {plant.name!r}: same input and "
            "output count, relative order and states)"
        )
    model = resolve_plant({"type": name}, key="model.type")
    problem = form_problem(plant, model)
    if problem:
        raise ConfigError(
            f"model.type: got {describe(model.name)}; it cannot be the model of plant.type "
            f"{plant.name!r}: {problem}; allowed: "
            + ", ".join(repr(t) for t in model_types(plant))
            + " (a plant type with the same input and output count, the same relative order "
            "and states the plant has)"
        )
    return model


def _resolve_declaration(controller: dict, key: str, default: str, cls: type, get, names,
                         group: str):
    """The declaration ``controller.<key>`` names (or is: the Python API may pass the object,
    which is then registered and replaced by its name in ``controller``)."""
    value = controller.get(key, default)
    if isinstance(value, cls):
        try:
            known = get(value.name)
        except KeyError:
            known = None
        try:  # a shipped or known object stays what it is; a new one is registered
            decl = value if known is value else register_declaration(value)
        except ValueError as exc:
            raise ConfigError(f"controller.{key}: {exc}") from None
        controller[key] = decl.name
        return decl
    if not isinstance(value, str):
        raise ConfigError(
            f"controller.{key}: got {describe(value)}; allowed: a string naming a {key}, or a "
            f"fpijax.{cls.__name__}"
        )
    try:
        return get(value)
    except KeyError:
        raise ConfigError(
            f"controller.{key}: got {describe(value)}{did_you_mean(value, names())}; "
            "allowed: one of "
            + ", ".join(repr(t) for t in names())
            + f" (installed packages add more under the entry-point group '{group}')"
        ) from None


def _resolve_kind(plant: Plant, raw_nominal: Mapping) -> Nominal:
    kind = raw_nominal.get("kind", plant.defaults.get("nominal", {}).get("kind", "vdp"))
    if isinstance(kind, Nominal):  # the Python API may pass a declaration itself
        try:
            return NOMINALS.register(kind)
        except ValueError as exc:
            raise ConfigError(f"nominal.kind: {exc}") from None
    if isinstance(kind, str):
        try:
            return get_nominal(kind)
        except KeyError:
            pass
    raise ConfigError(
        f"nominal.kind: got {describe(kind)}{did_you_mean(kind, nominal_kinds())}; "
        "allowed: one of "
        + ", ".join(repr(k) for k in nominal_kinds())
        + " (or a fpijax.Nominal; installed packages add kinds under the entry-point group "
        "'fpijax.nominals')"
    )


def _build_section(name: str, raw: Mapping, keys: Mapping[str, KeySpec], plant: Plant,
                   kind: str = ""):
    allowed = [k.split(".", 1)[1] for k in keys if k.startswith(name + ".")]
    values = {}
    for key, value in raw.items():
        dotted = f"{name}.{key}"
        if dotted not in keys:
            if name == "model" and key in plant.params:
                raise ConfigError(
                    f"{dotted}: got {describe(value)}; the approximate model form of "
                    f"{plant.name} has no {key}: it exists in the exact plant only "
                    f"(plant.{key})"
                )
            raise ConfigError(
                f"{key_text(dotted)}: unknown key (value {describe(value)})"
                f"{_owner(key, raw) if name == 'controller' else ''}"
                f"{did_you_mean(key, allowed)}; allowed keys in '{name}' for "
                f"{'model' if name == 'model' else 'plant'}.type {plant.name!r}: "
                f"{', '.join(allowed)}"
            )
        values[key] = coerce(keys[dotted], value)
    out = {}
    for key in allowed:
        if key in values:
            out[key] = values[key]
            continue
        default = keys[f"{name}.{key}"].default
        if default is REQUIRED and name == "controller":
            missing = [k for k in allowed if k not in values
                       and keys[f"{name}.{k}"].default is REQUIRED]
            raise ConfigError(
                f"{name}.{key}: missing; {', '.join(f'{name}.{k}' for k in missing)} "
                f"{'have' if len(missing) > 1 else 'has'} no default for plant.type "
                f"{plant.name!r} (the scale is the plant's): give "
                f"{'them' if len(missing) > 1 else 'it'} in the config, or declare "
                f"{'them' if len(missing) > 1 else 'it'} in the plant's defaults['controller']"
            )
        if default is REQUIRED:
            raise ConfigError(
                f"{name}.{key}: missing; nominal.kind {describe(kind)} for plant.type "
                f"{plant.name!r} needs {', '.join(allowed[1:])}"
            )
        out[key] = list(default) if isinstance(default, (list, tuple)) else default
    return Section(out)


def _owner(key: str, raw: Mapping) -> str:
    """' (a key of controller.law 'rfpt', not of the selected 'rotation')' for a key that
    belongs to a law or kinematic design other than the selected one, else ''."""
    for what, names, get, default in (("law", law_names, get_law, DEFAULT_LAW),
                                      ("kinematic", kinematic_names, get_kinematic,
                                       DEFAULT_KINEMATIC)):
        for other in names():
            try:
                params = get(other).params
            except Exception:  # an installed declaration that fails to load: not this key's
                continue
            if key in params:
                return (f" (a key of controller.{what} {other!r}, not of the selected "
                        f"{raw.get(what, default)!r})")
    return ""


_NAME = re.compile(r"[A-Za-z0-9._-]+")


# Greek letters that keys spell short (controller.lam is λ): a key spelled out, or misspelt
# as the letter's name ("lamda"), is matched against these long forms too.
_GREEK = {"lam": ("lambda", "lamda"), "mu": ("mu",), "eps": ("epsilon",), "phi": ("phi",),
          "tau": ("tau",), "omega": ("omega",), "sigma": ("sigma",), "theta": ("theta",)}
_NUMBERED = re.compile(r"([A-Za-z_]+)(\d+)")


def near_misses(key, allowed) -> list:
    """The names of ``allowed`` that ``key`` most likely meant, best first (at most two).

    **Arguments:**

    - ``key``: what the user wrote (a key, a plant type, a kind).
    - ``allowed``: the names it may be.

    **Returns:**

    An exact match of a Greek letter's name ("lamda", "lambda" → ``lam``) or of the case
    (``M2`` → ``m2``) first; then the closest spellings (difflib, ratio ≥ 0.6); for a
    numbered name that no spelling reaches (``m3`` where ``m1`` and ``m2`` exist), the same
    stem's numbers.
    """
    import difflib

    if not isinstance(key, str):
        return []
    allowed = [a for a in allowed if isinstance(a, str)]
    found = [a for a in allowed if key in _GREEK.get(a, ())]
    found += [a for a in allowed if a.lower() == key.lower() and a != key]
    spelled = {}
    for a in allowed:
        spelled.setdefault(a.lower(), a)
    for a in difflib.get_close_matches(key.lower(), list(spelled), n=2, cutoff=0.6):
        found.append(spelled[a])
    stem = _NUMBERED.fullmatch(key)
    if stem and not found:
        found += [a for a in allowed if (m := _NUMBERED.fullmatch(a)) and m[1] == stem[1]]
    unique = list(dict.fromkeys(found))
    return unique[:2]


def did_you_mean(key, allowed) -> str:
    """' (did you mean 'Lambda'?)' for a near miss among ``allowed``, else ''; two when two
    are as likely (' (did you mean 'm1' or 'm2'?)')."""
    close = near_misses(key, allowed)
    if not close:
        return ""
    return " (did you mean " + " or ".join(repr(c) for c in close) + "?)"


def from_dict(raw: Mapping | None) -> Config:
    """Validate a nested mapping (as parsed from YAML) into a :class:`Config`."""
    raw = {} if raw is None else raw
    if not isinstance(raw, Mapping):
        raise ConfigError(f"config: got {describe(raw)}; allowed: a mapping of sections")
    allowed = ["name", "description", *SECTIONS, *RESERVED]
    for key in raw:
        if key not in allowed:
            raise ConfigError(
                f"{key_text(key)}: unknown key (value {describe(raw[key])})"
                f"{did_you_mean(key, allowed)}; allowed top-level keys: " + ", ".join(allowed)
            )
    text: dict[str, str] = {"name": "config", "description": ""}
    for key in ("name", "description"):
        if key in raw:
            value = raw[key]
            if value is None and key == "description":
                value = ""
            if not isinstance(value, (str, int, float)) or isinstance(value, bool):
                raise ConfigError(f"{key}: got {describe(value)}; allowed: a string")
            text[key] = str(value) if not isinstance(value, int) or value.bit_length() < 64 \
                else describe(value)
    name = text["name"]
    if not _NAME.fullmatch(name) or name in (".", "..") or len(name) > MAX_NAME:
        raise ConfigError(
            f"name: got {describe(name)}; allowed: 1 to {MAX_NAME} letters, digits, '.', '_' "
            "and '-', not '.' or '..' (it names the results directory; without a name: it "
            "is the config file's name)"
        )
    sections = {name: _section_mapping(name, raw.get(name)) for name in SECTIONS}
    plant = resolve_plant(sections["plant"])
    if "name" not in raw and _NAME.fullmatch(plant.name) and len(plant.name) <= MAX_NAME:
        text["name"] = plant.name  # a config without a name is titled by its plant type
    if not isinstance(sections["plant"].get("type", ""), str):
        sections["plant"] = {**sections["plant"], "type": plant.name}
    kind = _resolve_kind(plant, sections["nominal"])
    if not isinstance(sections["nominal"].get("kind", ""), str):
        sections["nominal"] = {**sections["nominal"], "kind": kind.name}
    controller = dict(sections["controller"])
    law = _resolve_declaration(controller, "law", DEFAULT_LAW, Law, get_law, law_names,
                               "fpijax.laws")
    kinematic = _resolve_declaration(controller, "kinematic", DEFAULT_KINEMATIC, Kinematic,
                                     get_kinematic, kinematic_names, "fpijax.kinematics")
    sections["controller"] = controller
    if not kinematic.lambda_list and isinstance(controller.get("Lambda"), (list, tuple)):
        raise ConfigError(
            f"controller.Lambda: got {describe(controller['Lambda'])}; allowed: one number "
            f"under controller.kinematic {kinematic.name!r} (a list of r + 1 poles is "
            "backstepping's)"
        )
    model = _resolve_model(plant, sections["model"])
    if "type" in sections["model"] and not isinstance(sections["model"]["type"], str):
        sections["model"] = {**sections["model"], "type": model.name}
    keys = schema(plant, kind, law, kinematic, model)
    built = {name: _build_section(name, sections[name], keys, model if name == "model" else plant,
                                  kind.name)
             for name in SECTIONS}
    reserved = {}
    for section in RESERVED:
        if raw.get(section) is not None:
            if not isinstance(raw[section], Mapping):
                raise ConfigError(f"{section}: got {describe(raw[section])}; allowed: a mapping")
            reserved[section] = plain(raw[section])
    config = Config(**text, **built, **reserved, keys=keys)
    check_consistency(config)
    return config


def refuse_unknown_keys(section: str, raw: Mapping, allowed) -> None:
    """Raise ConfigError naming the first key of ``raw`` not in ``allowed``."""
    for key in raw:
        if key not in allowed:
            raise ConfigError(
                f"{section}.{key_text(key)}: unknown key (value {describe(raw[key])})"
                f"{did_you_mean(key, allowed)}; allowed keys in '{section}': "
                + ", ".join(allowed)
            )

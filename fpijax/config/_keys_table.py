"""``fpijax keys``: every key of a plant type's config with its default, range, unit and meaning.
"""

from __future__ import annotations

from fpijax.config._build import model_types, resolve_plant
from fpijax.config._schema import DEFAULT_PLANT, MAX_CYCLES, schema
from fpijax.kinematics import get_kinematic, kinematic_names
from fpijax.laws import get_law, law_names
from fpijax.nominals import nominal_kinds
from fpijax.plants import plant_types


def _default_text(value) -> str:
    if isinstance(value, float) and len(repr(value)) > 10:
        return f"{value:g}"
    if isinstance(value, list):
        return "[" + ", ".join(_default_text(v) for v in value) + "]"
    return repr(value)


def describe_keys(plant_type: str | None = None) -> str:
    """A table of every key: its default, unit, allowed range and meaning (for ``fpijax
    keys``); the nominal kinds other than the plant's own follow with their keys."""
    plant = resolve_plant({"type": plant_type or DEFAULT_PLANT})
    kind = plant.defaults.get("nominal", {}).get("kind", "vdp")
    keys = schema(plant, kind)
    rows = [(k, _default_text(s.default), s.unit, s.allowed, s.doc) for k, s in keys.items()]
    # model.type takes only the types that can model this plant (same order, inputs, states)
    rows = [(k, d, u, ", ".join(repr(t) for t in model_types(plant)) if k == "model.type"
             else a, doc) for k, d, u, a, doc in rows]
    others = [k for k in nominal_kinds() if k != kind]
    extra = []
    for other in others:
        for k, s in schema(plant, other).items():
            if k.startswith("nominal.") and k != "nominal.kind":
                extra.append((other, (k, _default_text(s.default), s.unit, s.allowed, s.doc)))
    for key, names, get in (("law", law_names, get_law),
                            ("kinematic", kinematic_names, get_kinematic)):
        selected = keys[f"controller.{key}"].default
        for other in names():
            if other == selected:
                continue
            decl = get(other)
            spec_of = schema(plant, kind, **{key: decl})
            others.append(f"controller.{key}: {other}")
            for name in decl.params:
                s = spec_of[f"controller.{name}"]
                extra.append((others[-1], (s.key, _default_text(s.default), s.unit, s.allowed,
                                           s.doc)))
    every = rows + [r for _, r in extra]
    w = [max(len(r[i]) for r in every) for i in range(4)]
    w[1], w[3] = min(w[1], 14), min(w[3], 34)

    def line(r):
        return f"{r[0]:<{w[0]}}  {r[1]:<{w[1]}}  {r[2]:<{w[2]}}  {r[3]:<{w[3]}}  {r[4]}"

    lines = [f"plant.type {plant.name!r}: {plant.doc}"]
    lines.append(line(("key", "default", "unit", "allowed", "meaning")))
    lines += [line(r) for r in rows]
    lines.append(
        f"t_end / dt is at most {MAX_CYCLES:.0e} cycles; t_skip at most the last cycle's time"
    )
    for other in others:
        lines.append(f"with {other}" if ":" in other else f"with nominal.kind: {other}")
        lines += [line(r) for o, r in extra if o == other]
    lines.append(
        f"(other plant types: {', '.join(t for t in plant_types() if t != plant.name)}: "
        "fpijax keys --plant TYPE)"
    )
    return "\n".join(lines)

"""The floor of a model-form error: the model controlling itself.

Where ``model.type`` differs from ``plant.type``, a point's floor is another plant type
(plant.type := model.type, every plant parameter at the model's value, the rest of the
configuration unchanged), so another compiled program. It runs once per distinct model
point, beside the points' own program: no per-point cost.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from fpijax.batch._evaluate import (
    check_plant,
    evaluate_points,
    floor_values,
    start_failed,
    with_plant_keys,
)
from fpijax.batch._floors import add_floor_ratios, distinct_rows
from fpijax.config._build import from_dict
from fpijax.config._config import Config


def is_form(config: Config) -> bool:
    """Whether the config's model is another declaration than its plant.

    **Returns:**

    True for a model-form config, whose floor is another program.
    """
    return config.model_type is not config.plant_type


def form_floor_config(config: Config) -> Config:
    """The model controlling itself.

    **Arguments:**

    - ``config``: a model-form config.

    **Returns:**

    A Config with plant.type := model.type, plant.* := model.* (plant-only parameters at
    0, as in docs/method.md) and only the initial states the model has.
    """
    model = config.model_type
    raw = config.to_dict()
    values = {k: v for k, v in raw["model"].items() if k != "type"}
    only = {k: 0.0 for k, v in model.params.items() if v.plant_only}  # plant-only: at 0
    raw["plant"] = {"type": model.name, **only, **values}
    raw["model"] = {"type": model.name, **values}
    raw["initial"] = {k: v for k, v in raw["initial"].items() if k in model.states}
    return from_dict(raw)


def form_floor_values(config: Config, values: Mapping[str, np.ndarray]) -> dict:
    """Each point's floor in :func:`form_floor_config`'s keys.

    **Arguments:**

    - ``config``: a model-form config.
    - ``values``: the swept keys → values of shape (P,).

    **Returns:**

    key → float values of shape (P,): a swept model.X sets plant.X and model.X; a swept
    plant.* is dropped (the floor's plant is the model), as is an ``initial.*`` of a state
    the model lacks; any other key is kept.
    """
    model = config.model_type
    out = {}
    for key, v in values.items():
        section, name = key.split(".", 1)
        if section == "plant" or (section == "initial" and name not in model.states):
            continue
        if section == "model":
            out[f"plant.{name}"] = np.asarray(v, float)
        out[key] = np.asarray(v, float)
    return out


def evaluate_with_form_floors(config: Config, values, batch_size, extra_floor=None, *,
                              doctor=True, prepared=None, **kwargs):
    """:func:`fpijax.batch._sweep.evaluate_with_floors` for a model-form config: the points
    in the plant's program, their distinct floors in the model's own.

    **Arguments:**

    - ``config``: a configuration whose model is another declaration than its plant.
    - ``values``: the swept keys → values of shape (P,).
    - ``batch_size``: points per compiled call.
    - ``extra_floor``: one more floor point (key → values of shape (1,)), or None.
    - ``doctor``: whether to check the plant declaration first.
    - ``prepared``: ``from_config(config)`` where the caller has it.
    - ``**kwargs``: passed to :func:`fpijax.batch._evaluate.evaluate_points` for the points
      (only ``devices`` for the floors).

    **Returns:**

    ``(summaries, timings, extra floor)``, as
    :func:`fpijax.batch._sweep.evaluate_with_floors` returns them; ``timings`` adds
    ``form_floor`` (the model type, the floors run, their compile and run seconds).
    """
    size = len(next(iter(values.values()))) if values else 1
    # Every plant parameter given: the doctor and start_failed read them (evaluate_points
    # batches only those that vary).
    points = with_plant_keys(config, values, size)
    from fpijax._params import from_config

    prepared = prepared or from_config(config)
    if doctor:
        check_plant(prepared, values, points, floor_values(config, values), size)
    out, timings = evaluate_points(config, points, batch_size, prepared=prepared, **kwargs)
    floor_cfg = form_floor_config(config)
    floors = form_floor_values(config, values)
    if extra_floor is not None:
        extra = form_floor_values(config, extra_floor)
        floors = {k: np.append(floors[k], extra[k]) for k in floors}
    n = size + (extra_floor is not None)
    floors = with_plant_keys(floor_cfg, floors, n)
    keys = sorted(floors)
    unique, inverse = distinct_rows(np.stack([floors[k] for k in keys], axis=1))
    unique_values = {k: unique[:, i] for i, k in enumerate(keys)}
    floor_kwargs = {k: v for k, v in kwargs.items() if k == "devices"}
    floor_summary, floor_timings = evaluate_points(
        floor_cfg, unique_values, batch_size, progress=False, label="form floor",
        **floor_kwargs,
    )
    add_floor_ratios(out, floor_summary, inverse[:size])
    out["start_failed"] = start_failed(prepared, points, out)
    extra_summary = None
    if extra_floor is not None:
        j = inverse[size]
        extra_summary = {k: np.asarray(v)[j] for k, v in floor_summary.items()}
    for key in ("compile_seconds", "run_seconds"):
        timings[key] = timings[key] + floor_timings[key]
    timings["form_floor"] = {"model_type": config.model_type.name,
                             "floors": len(unique),
                             **{k: floor_timings[k] for k in ("compile_seconds", "run_seconds")}}
    return out, timings, extra_summary


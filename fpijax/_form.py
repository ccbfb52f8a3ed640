"""Model forms (docs/method.md): the controller's model may be another plant declaration.

``model.type`` names the declaration whose force need Q̂ the controller uses; the plant
still measures and integrates. The model reads the plant's measured state by name: each
model state is the plant state of the same name. This module imports no JAX.
"""

from __future__ import annotations


def form_problem(plant, model) -> str | None:
    """Whether one plant declaration can be the controller's model of another.

    **Arguments:**

    - `plant`: the exact plant's :class:`~fpijax.Plant`.
    - `model`: the ``model.type``'s :class:`~fpijax.Plant`.

    **Returns:**

    None if it can (same inputs and outputs, same relative order, every model state a
    plant state by name), else the text of what differs, naming it.
    """
    if model is plant:
        return None
    if model.inputs != plant.inputs:
        return (f"it has {model.inputs} input(s) and output(s), plant.type {plant.name!r} "
                f"has {plant.inputs}")
    if model.order != plant.order:
        return (f"its relative order is {model.order}, that of plant.type {plant.name!r} is "
                f"{plant.order}")
    missing = [s for s in model.states if s not in plant.states]
    if missing:
        return (f"its state {missing[0]!r} is no state of plant.type {plant.name!r} (states "
                f"{', '.join(plant.states)}): the model reads the plant's state by name")
    return None


def model_plant(static):
    """The declaration the controller's model uses (``Static.model``, else the plant)."""
    model = getattr(static, "model", None)
    return static.plant if model is None else model


def state_picker(plant, model):
    """The map from the plant's state to the model's, by state name.

    **Arguments:**

    - `plant`, `model`: the two :class:`~fpijax.Plant` declarations
        (:func:`form_problem` None).

    **Returns:**

    s ↦ the model's state tuple, each component the plant state of the same name.
    """
    if model is plant or tuple(model.states) == tuple(plant.states):
        return lambda s: tuple(s)
    index = tuple(plant.states.index(name) for name in model.states)
    return lambda s: tuple(s[i] for i in index)


def floor_params(params, static):
    """The floor run of a form error: the model controlling itself.

    **Arguments:**

    - `params`: the run's :class:`~fpijax._params.RunParams` (batched or not).
    - `static`: its :class:`~fpijax._params.Static`.

    **Returns:**

    (params, static) with plant := model at the model's values, and ``initial.*`` taken
    by state name.
    """
    import numpy as np

    plant, model = static.plant, model_plant(static)
    initial = params.initial
    if tuple(model.states) != tuple(plant.states):
        initial = initial[..., np.asarray([plant.states.index(n) for n in model.states])]
    return (params._replace(plant=params.model, initial=initial),
            static._replace(plant=model, model=None))

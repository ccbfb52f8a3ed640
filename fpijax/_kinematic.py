"""The kinematic-design declaration (docs/method.md): errors → the desired response r_des.

A kinematic design is declared once, as a :class:`Kinematic`: its own parameters (each a
:class:`~fpijax.Param`, so a ``controller.<name>`` key) and two pure functions:

    aux = kinematic.prepare(p, r)                               # once per run
    r_des = kinematic.desired(y_N^(r), (e_0, …, e_{r−1}), E, aux, n, tau)   # every cycle

``prepare`` runs outside the cycle loop, so what depends only on parameters (backstepping's
polynomial coefficients) is computed once. The adaptive law then deforms r_des.

Designs are selected by ``controller.kinematic``: fpijax ships ``backstepping`` (the
default) and ``sliding``; installed packages add theirs under the entry-point group
``fpijax.kinematics``; :func:`fpijax.register` or a Python config add one in this process.
This module imports no JAX.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

from fpijax._law import check_declaration, type_name
from fpijax._pickling import reduce_declaration, values_of
from fpijax._plant import Param


@dataclass(frozen=True, eq=False)
class Kinematic:
    """A kinematic design: the tracking errors → the desired response r_des.

    Hashable by identity, so it can be a static argument of ``jax.jit``: the compiled
    program is keyed on the object, never on its name. Selected by ``controller.kinematic``
    once registered, or passed as the object in a Python config.

    **Arguments:**

    - `name`: the ``controller.kinematic`` that selects it.
    - `prepare`: ``prepare(p, r) -> aux``, any pytree, computed once per run from the
        parameters ``p`` and the relative order ``r`` (an int).
    - `desired`: ``desired(top, errors, E, aux, n, tau) -> r_des``: ``top`` is y_N^(r) at
        t_n, ``errors`` the tuple (e_0, …, e_{r−1}) of e_j = y_N^(j) − y^(j), ``E`` the
        integrated error τ·Σ_{i<n} e0_i, ``n`` the cycle index (int), ``tau`` the control
        cycle (time unit). Every signal is a scalar for m = 1 and of shape (m,) otherwise;
        r_des is in the unit of y^(r).
    - `params`: its own parameters, name → :class:`~fpijax.Param`, each the key
        ``controller.<name>`` while this design is selected (placeholders ``{y}``, ``{u}``,
        ``{t}``, ``{r}``, ``{s}`` in units; a NaN default: the plant or the config must
        give it).
    - `uses`: the shared controller keys ``p`` also holds (default ``("Lambda",)``);
        ``"Lambda"`` is ``controller.Lambda`` as an array of r + 1 poles (1/time unit; one
        given value fills every level).
    - `lambda_list`: whether ``controller.Lambda`` may be a list of r + 1 (else one number).
    - `doc`: one line on what it is (``fpijax keys``).

    In both functions ``p`` is a `param_type`: its `params`, then its `uses`, as
    ``p.<name>``. Derived at construction: `param_type`, and `values_type`, the NamedTuple
    type of its own values alone.

    **Raises:**

    - `ValueError` if `name` is empty, a parameter is no :class:`~fpijax.Param` or its name
        is no identifier or a shared controller key, or `uses` names an unknown key.
    """

    name: str
    prepare: Callable
    desired: Callable
    params: Mapping[str, Param] = field(default_factory=dict)
    uses: tuple[str, ...] = ("Lambda",)
    lambda_list: bool = True
    doc: str = ""

    def __post_init__(self):
        object.__setattr__(self, "uses", tuple(self.uses))
        object.__setattr__(
            self, "params", check_declaration("kinematic", self.name, self.params, self.uses)
        )
        fields = [(k, object) for k in (*self.params, *self.uses)]
        param_type = NamedTuple(type_name(self.name, "KinP"), fields)
        object.__setattr__(self, "param_type", values_of(param_type, self, "param_type"))
        own = [(k, object) for k in self.params]
        values = NamedTuple(type_name(self.name, "KinValues"), own)
        object.__setattr__(self, "values_type", values_of(values, self, "values_type"))

    def __reduce__(self):  # shipped: by reference; else by value (fpijax/_pickling.py)
        return reduce_declaration(self)

    def __repr__(self) -> str:
        return f"Kinematic({self.name!r})"

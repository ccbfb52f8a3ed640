"""The adaptive-law declaration (docs/method.md), in the style of optax's GradientTransformation.

A law turns the kinematic block's desired response r_des into the deformed response r_def
that the model inverse receives. It is declared once, as a :class:`Law`: its own parameters
(each a :class:`~fpijax.Param`, so a ``controller.<name>`` key with its validation, unit,
sweep axis and ``fpijax keys`` row) and three pure functions over a NamedTuple state:

    state = law.init(zero)                                  # zero: a 0 of the signal's shape
    r_def, phi, overflow = law.update(state, r_des, p, n, tau)
    state = law.observe(state, r_real, r_def, p)            # after the plant responded

The cycle applies the law only while adapting (``controller.adaptive`` and n ≥
``controller.start``) and observes the r_def actually used. The metrics never see the law's
state, except through the optional :attr:`Law.sigma_d`, a capability a law may offer.

Laws are selected by ``controller.law``: fpijax ships ``rotation`` and ``rfpt``; installed
packages add theirs under the entry-point group ``fpijax.laws``; :func:`fpijax.register` or a
Python config (``controller: {law: my_law}``) add one in this process. A name means one
declaration (fpijax/_registry.py). This module imports no JAX.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import NamedTuple

from fpijax._pickling import reduce_declaration, values_of
from fpijax._plant import Param

# Shared controller keys a law or kinematic design may read (``uses``), by the field of
# ControllerParams that holds each.
SHARED = {"Lambda": "lambdas", "D": "D", "D_q": "D_q", "adaptive": "adaptive", "start": "start"}


def check_declaration(what: str, name: str, params: Mapping, uses: tuple) -> MappingProxyType:
    """Check a law's or kinematic design's ``params`` and ``uses``.

    **Arguments:**

    - `what`: the kind of declaration, for messages (``"law"``, ``"kinematic"``).
    - `name`: its name; must be a non-empty string.
    - `params`: name → :class:`~fpijax.Param`; each name an identifier and not a shared
        controller key.
    - `uses`: the shared controller keys it reads (those of ``SHARED``).

    **Returns:**

    ``params``, frozen (a read-only mapping).

    **Raises:**

    - `ValueError` naming the declaration and what is malformed.
    """
    if not isinstance(name, str) or not name:
        raise ValueError(f"a {what} needs a non-empty name, got {name!r}")
    for key, param in params.items():
        if not isinstance(param, Param):
            raise ValueError(f"{what} {name!r}: params[{key!r}] must be a fpijax.Param")
        if not key.isidentifier() or key in SHARED or key in ("law", "kinematic", "response"):
            raise ValueError(
                f"{what} {name!r}: parameter name {key!r} must be an identifier and not a "
                f"shared controller key ({', '.join(SHARED)}, law, kinematic, response)"
            )
    unknown = [u for u in uses if u not in SHARED]
    if unknown:
        raise ValueError(
            f"{what} {name!r}: uses {unknown} unknown; allowed: {', '.join(SHARED)}"
        )
    return MappingProxyType(dict(params))


def bind(decl, own: Mapping, ctrl):
    """The ``p`` a law's or kinematic design's functions receive.

    **Arguments:**

    - `decl`: the :class:`Law` or :class:`~fpijax.Kinematic`.
    - `own`: its own values, a ``decl.values_type``.
    - `ctrl`: the run's ``ControllerParams`` (fpijax/_params.py), which holds the shared
        values it ``uses``.

    **Returns:**

    A ``decl.param_type``: its own values, then the shared ones.
    """
    shared = (getattr(ctrl, SHARED[u]) for u in decl.uses)
    return decl.param_type(*own, *shared)


def type_name(name: str, suffix: str) -> str:
    """A CamelCase type name from a declaration's name: ``("my-law", "LawP") → "MyLawLawP"``."""
    parts = "".join(c if c.isalnum() else "_" for c in name).split("_")
    return "".join(p.capitalize() for p in parts) + suffix


@dataclass(frozen=True, eq=False)
class Law:
    """An adaptive law: r_des → r_def, over a small state (module docstring).

    Hashable by identity, so it can be a static argument of ``jax.jit``: the compiled
    program is keyed on the object, never on its name. Selected by ``controller.law`` once
    registered, or passed as the object in a Python config.

    **Arguments:**

    - `name`: the ``controller.law`` that selects it.
    - `init`: ``init(zero) -> state``, a NamedTuple (or any pytree) of arrays; ``zero`` is a
        0 of the signal's shape (a scalar for m = 1, shape (m,) otherwise).
    - `update`: ``update(state, r_des, p, n, tau) -> (r_def, phi, overflow)``: the deformed
        response (the shape of r_des, unit of y^(r)), the law's adaptation angle (rad, a
        scalar; 0 for laws without one) and whether an input was clipped (bool). ``n`` is
        the cycle index (int), ``tau`` the control cycle (time unit).
    - `observe`: ``observe(state, r_real, r_def, p) -> state``, after the plant responded,
        with the r_def the cycle actually used.
    - `params`: its own parameters, name → :class:`~fpijax.Param`: each is the key
        ``controller.<name>`` while this law is selected (and only then). A unit may hold
        the placeholders ``{y}``, ``{u}``, ``{t}``, ``{r}``, ``{s}`` (the plant's output,
        input, time, y^(r) and y^(r−1) units). A default of NaN means no global default:
        the plant's ``defaults["controller"]`` or the config must give it.
    - `uses`: the shared controller keys ``p`` also holds (``"D"``, ``"D_q"``,
        ``"Lambda"``, ``"adaptive"``, ``"start"``).
    - `sigma_d`: optional ``sigma_d(state, r_real, r_def, p) -> σ_d`` (rad), called with the
        state after ``observe``: a cheaper σ_d = ∠_D(r_real, r_def) from what the state
        already holds. It must equal the metric; the contract tests hold it to that.
    - `doc`: one line on what it is (``fpijax keys``).

    In every function ``p`` is a `param_type`: its `params`, then its `uses`, as
    ``p.<name>``. Derived at construction: `param_type`, and `values_type`, the NamedTuple
    type of its own values alone (a field of the run's controller parameters).

    **Raises:**

    - `ValueError` if `name` is empty, a parameter is no :class:`~fpijax.Param` or its name
        is no identifier or a shared controller key, or `uses` names an unknown key.
    """

    name: str
    init: Callable
    update: Callable
    observe: Callable
    params: Mapping[str, Param] = field(default_factory=dict)
    uses: tuple[str, ...] = ()
    sigma_d: Callable | None = None
    doc: str = ""

    def __post_init__(self):
        object.__setattr__(self, "uses", tuple(self.uses))
        object.__setattr__(
            self, "params", check_declaration("law", self.name, self.params, self.uses)
        )
        fields = [(k, object) for k in (*self.params, *self.uses)]
        param_type = NamedTuple(type_name(self.name, "LawP"), fields)
        object.__setattr__(self, "param_type", values_of(param_type, self, "param_type"))
        own = [(k, object) for k in self.params]
        values = NamedTuple(type_name(self.name, "LawValues"), own)
        object.__setattr__(self, "values_type", values_of(values, self, "values_type"))

    def __reduce__(self):  # shipped: by reference; else by value (fpijax/_pickling.py)
        return reduce_declaration(self)

    def __repr__(self) -> str:
        return f"Law({self.name!r})"

"""The nominal contract (docs/method.md): a trajectory y_N(t) and its exact derivatives.

A :class:`Nominal` is declared once, like a :class:`~fpijax.Plant`: its parameters (each a
:class:`~fpijax.Param`, whose unit may say "{y}" and "{t}" for the plant's units), and three
pure functions over a small carry (``init``, ``chain``, ``advance``). From it fpijax derives
the ``nominal.*`` config keys, their validation and units, the sweepable keys and the
``fpijax keys`` rows. ``nominal.kind`` selects one by name; fpijax ships ``vdp``, ``sine``
and ``approach`` (fpijax/nominals/), installed packages add theirs under the entry-point
group ``fpijax.nominals``, and :meth:`Nominal.from_function` makes one from a Python
function of t, its derivatives by autodiff.

Autodiff through a kink returns one side's derivative and misses the impulse, so a piecewise
profile would feed the controller a silently wrong y_N^(r). A nominal made from a function is
therefore checked C^r before anything is simulated (:func:`smoothness_problem`, called by the
plant doctor): a kink is **refused**, naming the time and the derivative order, because a
warning would still let every number of the run rest on a wrong feed-forward.

This module imports no JAX at import time.
"""

from __future__ import annotations

import string
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, NamedTuple

from fpijax._jnp import jnp
from fpijax._pickling import reduce_declaration, values_of
from fpijax._plant import Param
from fpijax._registry import is_shipped_object

# Sample intervals of [0, t_end] for the C^r check: the step h = t_end / SAMPLES.
SAMPLES = 2000


def _no_carry(p):
    return ()


def _same(carry, p, dt, substeps):
    return carry


def _placeholders(unit: str) -> set[str]:
    return {name for _, name, _, _ in string.Formatter().parse(unit) if name is not None}


@dataclass(frozen=True, eq=False)
class Nominal:
    """A nominal trajectory kind: y_N(t) and its exact derivatives up to the plant's order.

    Hashable by identity, so it can be a static argument of ``jax.jit``: the compiled
    program is keyed on the object, never on its name. Selected by ``nominal.kind`` once
    registered, or passed as the object in a Python config (``nominal: {kind: it}``).

    **Arguments:**

    - `name`: the ``nominal.kind`` that selects it.
    - `params`: key → :class:`~fpijax.Param` (its ``nominal.<key>``). A unit may hold the
        placeholders ``{y}`` and ``{t}``, formatted with the plant's output and time units.
    - `chain`: ``chain(carry, t, p, order, offset) -> (y_N, y_N', …, y_N^(order))`` at time
        t (time unit), with ``p`` the parameters as ``p.<key>`` and ``offset`` the plant's
        output offset (0 unless `uses_plant_offset`). Each value is a scalar, or shape (m,)
        for m > 1, in the output unit per time unit to the power of its order.
    - `init`: ``init(p) -> carry`` at t = 0 (default: the empty carry ``()``).
    - `advance`: ``advance(carry, p, dt, substeps) -> carry`` over one control cycle dt
        (default: the carry unchanged; a nominal that is a function of t needs no carry).
    - `vector_keys`: whether a key may be a list of m values (one per output) when m > 1.
    - `required`: keys a config must give whatever their Param default (the default then
        only documents a typical value).
    - `uses_plant_offset`: the chain adds the plant's ``vdp_offset(p)`` (two_mass: l2), so
        y_N is measured from the plant's rest position.
    - `units`: optional ``units(y_unit, t_unit) -> {key: unit}`` for units no placeholder
        spells (vdp's coefficients read kg, N/m in metres and seconds); overrides Param
        units.
    - `smooth_check`: check C^r against finite differences before a run
        (:meth:`from_function` sets it: its derivatives come from autodiff of user code).
    - `doc`: one line on what the trajectory is (``fpijax keys``).

    Derived at construction: `param_type`, the NamedTuple type of ``p`` (one field per key).

    **Raises:**

    - `ValueError` if `name` is empty, a unit names a placeholder other than ``{y}`` and
        ``{t}``, `required` names a key not in `params`, or a key is ``kind``.
    - `TypeError` if a parameter is no :class:`~fpijax.Param`.
    """

    name: str
    params: Mapping[str, Param]
    chain: Callable
    init: Callable = _no_carry
    advance: Callable = _same
    vector_keys: bool = True
    required: tuple[str, ...] = ()
    uses_plant_offset: bool = False
    units: Callable | None = None
    smooth_check: bool = False
    doc: str = ""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"Nominal name: got {self.name!r}; allowed: a non-empty string")
        for key, param in self.params.items():
            if not isinstance(param, Param):
                raise TypeError(f"nominal {self.name!r}: params[{key!r}] is not a fpijax.Param")
            extra = _placeholders(param.unit) - {"y", "t"}
            if extra:
                raise ValueError(
                    f"nominal {self.name!r}: the unit {param.unit!r} of {key!r} names "
                    f"{sorted(extra)}; allowed placeholders: {{y}}, {{t}}"
                )
        unknown = set(self.required) - set(self.params)
        if unknown:
            raise ValueError(
                f"nominal {self.name!r}: required keys {sorted(unknown)} are not in params"
            )
        if "kind" in self.params:
            raise ValueError(f"nominal {self.name!r}: 'kind' is taken (nominal.kind selects it)")
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))
        object.__setattr__(self, "required", tuple(self.required))
        fields = [(key, Any) for key in self.params]
        camel = "".join(s.capitalize() for s in self.name.replace("-", "_").split("_"))
        param_type = NamedTuple(f"{camel or 'Nominal'}Params", fields)
        object.__setattr__(self, "param_type", values_of(param_type, self, "param_type"))

    def __reduce__(self):  # shipped: by reference; else by value (fpijax/_pickling.py)
        return reduce_declaration(self)

    def __repr__(self) -> str:
        # The on-disk executable cache digests Static's repr: a user's declaration names its
        # object too, so a redefinition under the same name never loads the old program.
        if is_shipped_object(self, "fpijax.nominals", "NOMINAL"):
            return f"Nominal({self.name!r})"
        return f"Nominal({self.name!r}, id={id(self):#x})"

    @property
    def keys(self) -> tuple[str, ...]:
        """The ``nominal.*`` keys, in declaration order."""
        return tuple(self.params)

    @property
    def defaults(self) -> dict[str, float]:
        """The keys a config may leave out, with their defaults (any plant)."""
        return {k: p.default for k, p in self.params.items() if k not in self.required}

    def plant_offset(self, plant, plant_params):
        """The ``offset`` its chain gets for a plant (output unit).

        **Arguments:**

        - `plant`: the :class:`~fpijax.Plant`.
        - `plant_params`: the exact plant's parameters.

        **Returns:**

        The plant's ``vdp_offset(plant_params)`` (two_mass: l2) if this nominal uses it and
        the plant has one, else 0.
        """
        if self.uses_plant_offset and plant.vdp_offset is not None:
            return plant.vdp_offset(plant_params)
        return 0.0

    def unit_of(self, key: str, y: str, t: str) -> str:
        """The unit of one key for a plant.

        **Arguments:**

        - `key`: the nominal key.
        - `y`, `t`: the plant's output and time units.

        **Returns:**

        The unit: from `units` where it gives one, else the Param unit with ``{y}`` and
        ``{t}`` filled in.
        """
        if self.units is not None:
            given = self.units(y, t)
            if key in given:
                return given[key]
        return self.params[key].unit.format(y=y, t=t)

    @classmethod
    def from_function(
        cls,
        name: str,
        fn: Callable,
        params: Mapping[str, Param] | None = None,
        *,
        doc: str = "",
        vector_keys: bool = True,
        required: tuple[str, ...] = (),
    ) -> Nominal:
        """A nominal y_N = fn(t, p) from a Python function of t.

        Its derivatives up to the plant's order r come from nested forward-mode autodiff
        (``jax.jvp`` in t), exact to rounding where ``fn`` is smooth.

        **Arguments:**

        - `name`: the ``nominal.kind`` that selects it.
        - `fn`: ``fn(t, p) -> y``, pure JAX, with t a float64 scalar (the plant's time unit)
            and ``p.<key>`` the parameters; returns a scalar, or shape (m,) for a plant with
            m outputs, in the plant's output unit. It must be C^r on [0, t_end] and defined
            a step t_end/2000 either side.
        - `params`: key → :class:`~fpijax.Param` (the ``nominal.<key>`` config keys);
            default none.
        - `doc`: one line on what the profile is.
        - `vector_keys`: whether a key may be a list of m values when m > 1.
        - `required`: keys a config must give.

        **Returns:**

        A :class:`Nominal` that offers the C^r check; pass it as ``nominal: {kind: it}`` in
        a Python config, or register it with ``fpijax.register`` to select it by name.

        **Raises:**

        - `TypeError` if `fn` is not callable (and what :class:`Nominal` raises for
            `name` and `params`).

        Before each run the plant doctor checks ``fn`` C^r over [0, t_end] and raises
        :class:`~fpijax.NominalError` at a kink, naming the derivative order and the time
        (the module docstring says why it refuses rather than warns).
        """
        if not callable(fn):
            raise TypeError(f"Nominal.from_function: fn must be callable, got {type(fn).__name__}")

        def chain(_, t, p, order, offset):
            return jvp_chain(lambda s: fn(s, p), t, order)

        chain.__name__ = getattr(fn, "__name__", "fn")
        return cls(name, params or {}, chain, vector_keys=vector_keys, required=required,
                   smooth_check=True, doc=doc)


def jvp_chain(f: Callable, t, order: int) -> tuple:
    """The derivatives of a function of t by nested forward-mode autodiff.

    **Arguments:**

    - `f`: ``f(t) -> y``, pure JAX, a scalar or an array per t.
    - `t`: the time, a float scalar (a tracer under jit).
    - `order`: the highest derivative, an int ≥ 0.

    **Returns:**

    The tuple (f(t), f'(t), …, f^(order)(t)), each shaped like f(t); exact to rounding.
    """
    import jax

    out, g = [f(t)], f
    for _ in range(order):
        g = (lambda h: lambda s: jax.jvp(h, (s,), (jnp.ones_like(s),))[1])(g)
        out.append(g(t))
    return tuple(out)


# ---------------------------------------------------------------------------------------
# Derivatives against finite differences: the C^r check of a user nominal, and the
# contract tests of every nominal.
# ---------------------------------------------------------------------------------------


class Mismatch(NamedTuple):
    """Where a nominal's derivative of order ``order`` is not continuous, near time ``t``, in
    output component ``component``. With ``how == "jump"``, ``before`` and ``after`` are the
    autodiff values of y^(order) at ``t`` and ``t_after``, either side of the jump; with
    ``how == "difference"`` (a nominal with a carry, not refined), the autodiff value and
    the central difference of order − 1."""

    order: int
    t: float
    t_after: float  # the kink lies in [t, t_after] (a jump); = t for a difference
    before: float
    after: float
    component: int
    how: str


def sampled_chain(nominal: Nominal, p, order: int, h: float, n: int, offset=0.0, substeps=16):
    """A nominal's chain on a uniform time grid, on the host.

    A nominal with a carry is advanced from t = 0 (and its value at −h extrapolated by the
    same advance backwards).

    **Arguments:**

    - `nominal`: the :class:`Nominal`.
    - `p`: its parameters, a ``nominal.param_type``.
    - `order`: the highest derivative.
    - `h`: the grid step (time unit).
    - `n`: the last sample index.
    - `offset`: the plant's output offset the chain adds.
    - `substeps`: RK4 substeps per step of a carry's ``advance``.

    **Returns:**

    (y_N, …, y_N^(order)) at t = −h, 0, h, …, n·h: a NumPy array (n + 2, order + 1, m),
    m = 1 for a scalar output.
    """
    import jax
    import numpy as np

    def values(carry, t):
        return _stacked(nominal.chain(carry, t, p, order, offset))

    if not jax.tree.leaves(nominal.init(p)):  # a function of t: every time at once
        return np.asarray(jax.jit(jax.vmap(lambda t: values((), t)))(
            h * jnp.arange(-1, n + 1, dtype=float)))

    @jax.jit
    def run(carry0):
        def step(carry, t):
            return nominal.advance(carry, p, h, substeps), values(carry, t)

        _, ahead = jax.lax.scan(step, carry0, h * jnp.arange(n + 1, dtype=float))
        behind = values(nominal.advance(carry0, p, -h, substeps), jnp.asarray(-h))
        return jnp.concatenate([behind[None], ahead])

    return np.asarray(run(nominal.init(p)))


def _stacked(chain) -> jnp.ndarray:
    """A chain (y, y', …) of scalars or (m,) arrays as one (order + 1, m) array."""
    out = [jnp.atleast_1d(v) for v in chain]
    m = max(v.shape[0] for v in out)
    return jnp.stack([jnp.broadcast_to(v, (m,)) for v in out])


def _screen(y, y_top, h: float, order: int):
    """Stage 1, on the sample grid: (ratio, j, i, c) of every sample where autodiff y^(j)
    and the central difference of y^(j−1) differ by more than allowed (NaN included)."""
    import numpy as np

    eps = np.finfo(float).eps
    flagged = []
    for j in range(1, order + 1):
        derivative = y[1:-1, j]
        difference = (y[2:, j - 1] - y[:-2, j - 1]) / (2.0 * h)
        top = np.abs(y_top[:, j + 2])
        near = np.maximum(np.maximum(top[:-2], top[1:-1]), top[2:])
        scale = np.max(np.abs(y[:, j]), axis=0)
        below = np.max(np.abs(y[:, j - 1]), axis=0)
        allowed = 4.0 * h * h / 6.0 * near + 1e-7 * scale + 64.0 * eps * below / h
        gap = np.abs(derivative - difference)
        ratio = np.where(np.isfinite(gap), gap / np.maximum(allowed, 1e-300), np.inf)
        for i, c in np.argwhere(~(gap <= allowed)):
            flagged.append((float(ratio[i, c]), j, int(i), int(c),
                            float(derivative[i, c]), float(difference[i, c])))
    return flagged


def _fine_grids(nominal, p, order: int, centres, h: float, offset, fine: int = 200):
    """Times (len(centres), fine + 1) spanning [c − h, c + h] around each centre, and the
    chain there, (len(centres), fine + 1, order + 1, m), in one compiled call."""
    import jax
    import numpy as np

    ts = np.asarray(centres, float)[:, None] + np.linspace(-h, h, fine + 1)[None, :]
    grid = jax.jit(jax.vmap(jax.vmap(
        lambda t: _stacked(nominal.chain((), t, p, order, offset)))))(jnp.asarray(ts))
    return ts, np.asarray(grid)


def _locate_jump(ts, y, order: int, scales):
    """Stage 2, on one fine grid (times ``ts``, chain ``y``): (k, t_before, t_after, before,
    after, c) of the lowest order k <= ``order`` whose autodiff y^(k) steps once by far more
    than its neighbouring steps (a jump), or None (the screen's flag was a smooth
    function's curvature, or a jump above ``order``)."""
    import numpy as np

    eps = np.finfo(float).eps
    for k in range(order + 1):
        steps = np.diff(y[:, k], axis=0)  # (fine, m)
        mid = steps[1:-1]
        odd = np.abs(mid - 0.5 * (steps[:-2] + steps[2:]))  # what a straight line does not
        floor = np.maximum(1e-6 * scales[k], 1e3 * eps * np.max(np.abs(y[:, k]), axis=0))
        allowed = np.maximum(16.0 * np.abs(steps[2:] - steps[:-2]), floor)
        bad = ~(odd <= allowed)
        if bad.any():
            score = np.where(bad, odd / np.maximum(allowed, 1e-300), -1.0)
            l, c = np.unravel_index(np.argmax(score), score.shape)
            return (k, float(ts[l + 1]), float(ts[l + 2]), float(y[l + 1, k, c]),
                    float(y[l + 2, k, c]), int(c))
    return None


def derivative_mismatch(nominal: Nominal, p, order: int, t_end: float, offset=0.0,
                        samples: int = SAMPLES, refine: int = 64) -> Mismatch | None:
    """Where a nominal's derivatives up to ``order`` are not continuous over [0, t_end].

    Stage 1 screens the sample times t_i = i·h, h = t_end/samples: for j = 1..order, the
    autodiff y^(j)(t_i) against the central difference (y^(j−1)(t_i + h) − y^(j−1)(t_i − h))/(2h).
    For a smooth function they differ by at most h²/6·|y^(j+2)| near t_i (Taylor); allowed is
    4× that bound (y^(j+2) from autodiff at t_i and its neighbours), plus 1e-7 of y^(j)'s
    scale and the difference's rounding. A kink of y^(j−1) within h/2 of a sample moves the
    difference by at least a quarter of the jump of y^(j), far more than that.
    Stage 2 (a nominal without carry) takes the ``refine`` worst flags and looks, on a grid
    100× finer around each, for the lowest order whose autodiff value jumps: it names the
    order and the time of the kink, and clears flags that were only curvature (or a chain
    whose higher derivatives belong to another order's function, as approach's).

    **Arguments:**

    - `nominal`: the :class:`Nominal`.
    - `p`: its parameters, a ``nominal.param_type``.
    - `order`: r: derivatives 0..r are checked.
    - `t_end`: the end of the interval (time unit).
    - `offset`: the plant's output offset the chain adds.
    - `samples`: the number of sample intervals (h = t_end/samples).
    - `refine`: how many of the worst flags stage 2 examines.

    **Returns:**

    The :class:`Mismatch` of the lowest-order discontinuous derivative at its earliest
    time, or None if the nominal is C^order there.
    """
    import jax
    import numpy as np

    from fpijax._precision import enable_x64

    enable_x64()
    h = float(t_end) / samples
    y = sampled_chain(nominal, p, order, h, samples, offset)  # (n + 2, order + 1, m)
    # The two derivatives above, for the Taylor bound only: the values checked are those
    # of the chain a run uses (a chain may depend on its order, as approach's does).
    above = sampled_chain(nominal, p, order + 2, h, samples, offset)[:, order + 1:]
    flagged = _screen(y, np.concatenate([y, above], axis=1), h, order)
    if not flagged:
        return None
    if jax.tree.leaves(nominal.init(p)):  # a carry: no cheap fine grid; report the screen
        _, j, i, c, derivative, difference = min(flagged, key=lambda f: (f[1], f[2]))
        return Mismatch(j, i * h, i * h, derivative, difference, c, "difference")
    scales = np.max(np.abs(y), axis=0)  # (order + 1, m)
    scales = np.max(scales, axis=1)
    found = []
    times = []
    for _, _, i, _, _, _ in sorted(flagged, reverse=True):
        if i not in times:
            times.append(i)
        if len(times) == refine:
            break
    ts, grids = _fine_grids(nominal, p, order, [i * h for i in times], h, offset)
    for t_fine, y_fine in zip(ts, grids):
        jump = _locate_jump(t_fine, y_fine, order, scales)
        if jump is not None:
            found.append(jump)
    if not found:
        return None
    k, t0, t1, before, after, c = min(found, key=lambda f: (f[0], f[1]))
    return Mismatch(k, t0, t1, before, after, c, "jump")


def smoothness_problem(nominal: Nominal, p, order: int, t_end: float, t_unit: str = "",
                       y_unit: str = "", offset=0.0) -> str | None:
    """The C^r check of a nominal, as a refusal's text (:func:`derivative_mismatch`).

    **Arguments:**

    - `nominal`: the :class:`Nominal`.
    - `p`: its parameters, a ``nominal.param_type``.
    - `order`: r, the plant's relative order: derivatives 0..r must be continuous.
    - `t_end`: the end of the checked interval [0, t_end] (time unit).
    - `t_unit`, `y_unit`: the plant's time and output units, for the message.
    - `offset`: the plant's output offset the chain adds (0 unless it uses one).

    **Returns:**

    None if ``nominal`` is C^order over [0, t_end], else what is wrong, naming the
    derivative order, the time and the autodiff values either side.
    """
    found = derivative_mismatch(nominal, p, order, t_end, offset)
    if found is None:
        return None
    tu = f" {t_unit}" if t_unit else ""
    t = (f"between t = {found.t:.9g} and {found.t_after:.9g}{tu}" if found.how == "jump"
         else f"near t = {found.t:.6g}{tu}")
    where = f" (output component {found.component})" if found.component else ""
    unit = ""
    if y_unit:
        power = "" if found.order == 1 else f"^{found.order}"
        unit = f" {y_unit}" if found.order == 0 else f" {y_unit}/{t_unit}{power}"
    what = "the profile itself" if found.order == 0 else f"its derivative of order {found.order}"
    if found.how == "jump":
        seen = f"autodiff gives {found.before:.6g}{unit} before and {found.after:.6g}{unit} after"
    else:
        seen = (f"autodiff gives {found.before:.6g}{unit}, the central difference of order "
                f"{found.order - 1} gives {found.after:.6g}{unit}")
    return (
        f"nominal {nominal.name!r}: {what} jumps {t}{where}: {seen}; the plant "
        f"(relative order {order}) needs y_N and its derivatives up to order {order} "
        f"continuous (C^{order}), or the feed-forward is wrong there (autodiff through a kink "
        "returns one side and misses the impulse): smooth the profile (a logistic, or a "
        f"smoothstep of degree {2 * order + 1})"
    )

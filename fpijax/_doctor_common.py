"""What every doctor shares: how a user function is called so that what it raises names its
declaration, and how a value it returned is described in a message.

A declaration's function is user code traced by JAX. Whatever it raises while the doctor
traces it (a TypeError, a tracer error from NumPy inside it, an AttributeError from a
``p.<name>`` it does not declare) is re-raised as the declaration kind's error (a
:class:`~fpijax.ConfigError`: the CLI prints it and exits 2), naming the declaration, the
function and what went wrong, with the original chained as ``__cause__``.
"""

from __future__ import annotations

import math

import numpy as np

from fpijax._jnp import jnp

#: the shared controller keys a law or kinematic design may declare in ``uses``
SHARED_KEYS = ("Lambda", "D", "D_q", "adaptive", "start")


def describe_value(x) -> str:
    """What a user function returned, in words: "a tuple of 2", "shape (2,) and dtype
    float64", "a str"."""
    if isinstance(x, (tuple, list, dict)):
        return f"a {type(x).__name__} of {len(x)}"
    try:
        return f"shape {tuple(jnp.shape(x))} and dtype {jnp.result_type(x)}"
    except TypeError:
        return f"a {type(x).__name__}"


def is_array_of(x, shape=(), kind: str = "float") -> bool:
    """Whether ``x`` is one array (not a tuple) of ``shape`` and of the dtype ``kind``
    (``"float"``: a real float; ``"bool"``; ``"number"``: float, integer or bool)."""
    if isinstance(x, (tuple, list, dict)) or x is None:
        return False
    try:
        dtype = jnp.result_type(x)
        if tuple(jnp.shape(x)) != tuple(shape):
            return False
    except TypeError:
        return False
    if kind == "float":
        return bool(jnp.issubdtype(dtype, jnp.floating))
    if kind == "bool":
        return bool(jnp.issubdtype(dtype, jnp.bool_))
    return bool(jnp.issubdtype(dtype, jnp.number) or jnp.issubdtype(dtype, jnp.bool_))


def traced_error_hint(exc: BaseException, decl, p_types: tuple = ()) -> str:
    """Why a user function failed while traced, and what to change, from the exception.

    **Arguments:**

    - `exc`: what it raised.
    - `decl`: the declaration (its ``params`` and, for a law or kinematic design, ``uses``).
    - `p_types`: the types of the ``p`` its functions receive: an AttributeError on one of
        them is a key it reads without declaring it.

    **Returns:**

    A clause for the message ("it reads p.D, which ...", or the exception's first line).
    """
    import jax

    if isinstance(exc, AttributeError) and p_types and isinstance(getattr(exc, "obj", None),
                                                                   p_types):
        name = getattr(exc, "name", None) or "?"
        own = ", ".join(getattr(decl, "params", {})) or "none"
        uses = getattr(decl, "uses", None)
        if uses is None:  # a nominal: p holds its params only
            return (f"it reads p.{name}, which is not one of its params ({own}); declare "
                    f"{name!r} as a Param of the nominal")
        shared = (f"add {name!r} to its uses (the shared keys: {', '.join(SHARED_KEYS)})"
                  if name in SHARED_KEYS else f"declare {name!r} as a Param in its params")
        return (f"it reads p.{name}, which is neither one of its params ({own}) nor of its "
                f"uses ({', '.join(uses) or 'none'}); {shared}")
    if isinstance(exc, (jax.errors.TracerArrayConversionError,
                        jax.errors.ConcretizationTypeError,
                        jax.errors.TracerBoolConversionError,
                        jax.errors.TracerIntegerConversionError)):
        return (f"{type(exc).__name__}: it converts a traced value to NumPy or to a Python "
                "number or bool (np.sin(t), float(x), `if x > 0:`); write it in jax.numpy "
                "(jnp.sin, jnp.where), which JAX can trace")
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"it raised {type(exc).__name__}" + (f": {text[:300]}" if text else "")


def call_user(error: type, label: str, what: str, fn, *args, decl=None, p_types: tuple = ()):
    """``fn(*args)``, a user function; what it raises becomes ``error`` naming it.

    **Arguments:**

    - `error`: the declaration kind's error class (LawError, KinematicError, NominalError).
    - `label`: the declaration in words ("law 'my_law'").
    - `what`: the function ("update").
    - `fn`, `*args`: the call.
    - `decl`, `p_types`: as for :func:`traced_error_hint`.

    **Returns:**

    What ``fn`` returned; raises ``error`` from the original exception otherwise.
    """
    try:
        return fn(*args)
    except error:
        raise
    except Exception as exc:  # a user's function: any error is the declaration's
        hint = traced_error_hint(exc, decl, p_types)
        raise error(f"{label}: its {what} failed while traced: {hint}") from exc


def leaves_text(tree) -> str:
    """A pytree's leaves as "(shape (), float64), (shape (2,), bool)" for a message."""
    import jax

    leaves = jax.tree.leaves(tree)
    return "(" + "; ".join(describe_value(x) for x in leaves) + ")" if leaves else "()"


def same_carry(before, after) -> str | None:
    """Why ``after`` cannot follow ``before`` in a ``lax.scan`` carry (another tree
    structure, or a leaf of another shape or dtype), or None where it can."""
    import jax

    s0, s1 = jax.tree.structure(before), jax.tree.structure(after)
    if s0 != s1:
        return f"its structure is {s1}, where the first was {s0}"
    for i, (a, b) in enumerate(zip(jax.tree.leaves(before), jax.tree.leaves(after))):
        try:
            same = (tuple(jnp.shape(a)) == tuple(jnp.shape(b))
                    and jnp.result_type(a) == jnp.result_type(b))
        except TypeError:
            same = False
        if not same:
            return (f"its leaf {i} has {describe_value(b)}, where the first state's has "
                    f"{describe_value(a)}")
    return None


def value_text(x) -> str:
    """A host value for a message: a number, or a short list of numbers."""
    x = np.asarray(x)
    if x.ndim == 0:
        v = x.item()
        return f"{v:.6g}" if isinstance(v, float) and math.isfinite(v) else str(v)
    return "[" + ", ".join(value_text(v) for v in x.reshape(-1)[:8]) + (
        ", ..." if x.size > 8 else "") + "]"

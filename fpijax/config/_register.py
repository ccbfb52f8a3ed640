"""``fpijax.register``: one entry point for every kind of declaration (plant, law, kinematic
design, nominal trajectory), dispatched on the declaration's class; ``--plugin`` files
(:func:`load_plugin`); and what a result records of the declarations it used
(:func:`declarations_record`). This module imports no JAX."""

from __future__ import annotations

from fpijax.kinematics import KINEMATICS
from fpijax.laws import LAWS
from fpijax.nominals import NOMINALS
from fpijax.plants import PLANTS


def _registry_of(decl):
    """(register, is_builtin) of the registry of ``decl``'s class."""
    for registry in (PLANTS, LAWS, KINEMATICS, NOMINALS):
        if isinstance(decl, registry.cls):
            return registry.register, registry.is_builtin
    raise TypeError(
        "register expects a fpijax.Plant, fpijax.Law, fpijax.Kinematic or fpijax.Nominal, got "
        f"{type(decl).__name__}"
    )


def register(decl, *, replace: bool = False):
    """Make a declaration selectable by its name; returns it.

    **Arguments:**

    - `decl`: a :class:`~fpijax.Plant` (``plant.type``), :class:`~fpijax.Law`
      (``controller.law``), :class:`~fpijax.Kinematic` (``controller.kinematic``) or
      :class:`~fpijax.Nominal` (``nominal.kind``).
    - `replace`: use ``decl`` instead of the declaration fpijax ships under its name, in
      this process.

    **Returns:**

    The declaration its name now means. A declaration is its content (its functions' code,
    the globals and closure values they read, its defaults and Params): one with the content
    of the declaration already under its name is that one, and that one is returned (a
    notebook cell re-runs). One with other content replaces it in this process, with one
    :class:`~fpijax.RedeclarationWarning`; a name fpijax ships is refused (ValueError)
    unless ``replace``.
    """
    return _registry_of(decl)[0](decl, replace=replace)


def is_builtin(decl) -> bool:
    """Whether ``decl`` is one of fpijax's own declarations (not a user's or a copy); False
    for a declaration of a class no registry here knows."""
    try:
        check = _registry_of(decl)[1]
    except TypeError:
        return False
    return check(decl)


def load_plugin(path) -> list:
    """Import a user's Python file that declares plants, laws, kinematic designs, nominals
    or forms (``--plugin``), and register every declaration it binds at top level.

    The file runs as a module of its own (``fpijax_plugin_<stem>``), and its functions are
    pickled by value (cloudpickle), so a process that never read the file (a Dask worker)
    gets them. Its declarations follow the content rule of :func:`register`: the file run
    again unchanged registers nothing new; edited, it replaces what it declared before.

    **Arguments:**

    - `path`: the file (``.py``).

    **Returns:**

    The declarations it registered (each the one its name now means).

    **Raises:**

    - :class:`~fpijax.ConfigError` where the file is missing or not a ``.py`` file, or
      raises while it runs (the message holds its traceback, from the file's own frames).
    """
    import importlib.util
    import sys
    import traceback
    from pathlib import Path

    from fpijax._errors import ConfigError
    from fpijax._registry import PLUGIN_DECLARATIONS

    file = Path(path).expanduser()
    if file.suffix != ".py" or not file.is_file():
        raise ConfigError(f"--plugin: got {str(path)!r}; allowed: an existing Python file (.py)")
    resolved = str(file.resolve())
    name = "fpijax_plugin_" + "".join(c if c.isalnum() else "_" for c in file.stem)
    spec = importlib.util.spec_from_file_location(name, resolved)
    module = importlib.util.module_from_spec(spec)
    previous = sys.modules.get(name)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException as exc:
        if previous is None:
            sys.modules.pop(name, None)
        else:
            sys.modules[name] = previous
        if isinstance(exc, KeyboardInterrupt):
            raise
        frames = traceback.extract_tb(exc.__traceback__)
        own = [i for i, f in enumerate(frames) if f.filename == resolved]
        shown = traceback.format_list(frames[own[0]:] if own else frames)
        raise ConfigError(
            f"--plugin {path}: the file raised {type(exc).__name__} while it was imported: "
            f"{exc}\nTraceback (most recent call last):\n"
            + "".join(shown) + "".join(traceback.format_exception_only(exc))
        ) from None
    try:
        import cloudpickle

        cloudpickle.register_pickle_by_value(module)
    except (ImportError, ValueError):  # pickled by reference then: the file must be there
        pass
    registered = []
    for value in list(vars(module).values()):
        if any(isinstance(value, r.cls) for r in (PLANTS, LAWS, KINEMATICS, NOMINALS)):
            try:
                decl = register(value)
            except ValueError as exc:  # a shipped name
                raise ConfigError(f"--plugin {path}: {exc}") from None
            if decl is value:
                PLUGIN_DECLARATIONS[id(decl)] = (decl, resolved)
            registered.append(decl)
    return registered


# The declarations a config uses, by the key that names each.
_USED = (("plant.type", "plant_type", PLANTS), ("model.type", "model_type", PLANTS),
         ("nominal.kind", "nominal_kind", NOMINALS), ("controller.law", "law", LAWS),
         ("controller.kinematic", "kinematic", KINEMATICS))


def declarations_record(config) -> dict:
    """What a result records of the declarations its config used (its provenance), and
    what resume compares.

    **Arguments:**

    - `config`: a validated :class:`~fpijax.Config`.

    **Returns:**

    key → ``{"name", "content", "origin", ...}`` for ``plant.type``, ``model.type``,
    ``nominal.kind``, ``controller.law`` and ``controller.kinematic``: ``content`` is the
    declaration's content hash (fpijax/_content.py), ``origin`` one of ``"shipped"``,
    ``"entry point"`` (with ``entry_point``, ``distribution``, ``version``), ``"plug-in
    file"`` (with ``path``) or ``"object"``.
    """
    from fpijax._content import content_hash

    out = {}
    for key, attr, registry in _USED:
        decl = getattr(config, attr)
        out[key] = {"name": decl.name, "content": content_hash(decl), **registry.origin(decl)}
    return out


def declaration_changes(recorded: dict, now: dict) -> list[str]:
    """The declarations whose content differs between two :func:`declarations_record`.

    **Returns:**

    One text per changed declaration, naming its key, its name and both content hashes.
    """
    changes = []
    for key, then in recorded.items():
        current = now.get(key)
        if not isinstance(then, dict) or current is None:
            continue
        if then.get("content") != current["content"] or then.get("name") != current["name"]:
            changes.append(
                f"{key} {current['name']!r} ({current['origin']}) has content "
                f"{current['content'][:16]}…, the run it continues used "
                f"{str(then.get('content'))[:16]}…"
            )
    return changes

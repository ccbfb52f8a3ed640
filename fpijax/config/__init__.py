"""YAML configuration → a validated :class:`Config`, before any computation.

The schema is generated from the declarations: the plant type's parameters (default, unit,
range), its state names (``initial.*``), its per-plant defaults of the other sections, the
nominal kind's keys, the selected adaptive law's and kinematic design's own keys
(``controller.law``, ``controller.kinematic``: a law's keys exist only while it is
selected), and the common controller and simulation keys. Every key is spelled as in
docs/method.md (``plant.m2``, ``controller.D_q``, ...). A key left out takes its default, so
a config holding only ``name: x`` is the paper preset. Anything unknown, mistyped or
non-physical raises :class:`~fpijax.ConfigError`, whose message names the key, the value
(capped by :func:`fpijax._errors.describe`) and what is allowed.

Validation is complete and early:
- every numeric key has a finite range (``fpijax keys`` lists them all); integer keys take
  whole numbers in range; subnormal magnitudes are refused everywhere;
- cross-key rules (``_points``): dt <= t_end, at most ``MAX_CYCLES`` cycles, and t_skip at
  most the last cycle's time; :func:`check_point` and the vectorized :func:`check_points`
  apply them to grid points, naming the point;
- ``_resources`` sizes a run or sweep before it computes.

One concept per module: ``_schema`` (what each key accepts), ``_config`` (the container),
``_coerce`` (one value), ``_build`` (a mapping into a Config), ``_points`` (cross-key rules),
``_load`` (files and overrides), ``_resources`` (memory and disk), ``_keys_table``
(``fpijax keys``). The layer sits above the declarations (their Params give its keys) and
below ``batch`` (a sweep runs a Config). It imports no JAX, so ``fpijax check``, ``fpijax
keys`` and ``--help`` stay fast.

Choice: hand-written validation rather than pydantic. The schema changes with ``plant.type``
and ``nominal.kind`` (resolved first, from the raw mapping), and every refusal must read
"key: got value; allowed: ..." with the range from the declaration; pydantic's generated
messages would have to be caught and rewritten one by one, for a few dozen lines saved.
"""

from fpijax._errors import ConfigError as ConfigError
from fpijax.config._build import from_dict as from_dict
from fpijax.config._config import Config as Config
from fpijax.config._config import Section as Section
from fpijax.config._cost import check_duration as check_duration
from fpijax.config._cost import estimate_cost as estimate_cost
from fpijax.config._keys_table import describe_keys as describe_keys
from fpijax.config._load import load_config as load_config
from fpijax.config._load import normalize_overrides as normalize_overrides
from fpijax.config._load import parse_set as parse_set
from fpijax.config._points import check_point as check_point
from fpijax.config._points import check_points as check_points
from fpijax.config._resources import check_resources as check_resources
from fpijax.config._resources import estimate_disk as estimate_disk
from fpijax.config._resources import estimate_memory as estimate_memory
from fpijax.config._resources import size_text as size_text
from fpijax.config._schema import KeySpec as KeySpec
from fpijax.config._schema import schema as schema

"""The identity of a resolved config: what a sweep's manifest, a resumable sweep's chunk plan
and the processes of a distributed sweep compare."""

from __future__ import annotations

import hashlib
import json

from fpijax._jsonio import json_default


def config_hash(config) -> str:
    """The sha256 of a resolved config.

    **Arguments:**

    - `config`: a :class:`~fpijax.Config` (its ``to_dict()`` is hashed) or its dict.

    **Returns:**

    The hex digest of the dict as JSON with sorted keys (NumPy values as Python ones).
    """
    raw = config.to_dict() if hasattr(config, "to_dict") else config
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=json_default)
    return hashlib.sha256(text.encode()).hexdigest()


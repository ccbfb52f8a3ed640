"""fpijax: which parameters of my model must I identify precisely?

Batched JAX simulations of a Fixed-Point-Iteration adaptive controller with rotational
adaptive deformations, and the parameter-estimation-error significance metrics built on it.
"""

__version__ = "0.1.0"

from .config import Config as Config
from .config import ConfigError as ConfigError
from .config import load_config as load_config
from .gsa import GSAResult as GSAResult
from .gsa import gsa as gsa
from .identify import IdentifyResult as IdentifyResult
from .identify import identify as identify
from .results import load as load
from .run import RunResult as RunResult
from .run import run as run
from .sensitivity import SensitivityResult as SensitivityResult
from .sensitivity import sensitivity as sensitivity
from .sweep import SweepResult as SweepResult
from .sweep import sweep as sweep

"""fpijax: which parameters of my model must I identify precisely?

Batched JAX simulations of a Fixed-Point-Iteration adaptive controller with rotational
adaptive deformations, and the parameter-estimation-error significance metrics built on it.
"""

__version__ = "0.1.0"

from .config import Config as Config, ConfigError as ConfigError, load_config as load_config
from .results import load as load
from .run import RunResult as RunResult, run as run
from .sweep import SweepResult as SweepResult, sweep as sweep
from .sensitivity import SensitivityResult as SensitivityResult, sensitivity as sensitivity
from .identify import IdentifyResult as IdentifyResult, identify as identify
from .gsa import GSAResult as GSAResult, gsa as gsa

"""fpijax: which parameters of my model must I identify precisely?

Batched JAX simulations of a Fixed-Point-Iteration adaptive controller with rotational
adaptive deformations, and the parameter-estimation-error significance metrics built on it.
"""

__version__ = "0.1.0"

from fpijax.io._config import Config as Config
from fpijax.io._config import ConfigError as ConfigError
from fpijax.io._config import load_config as load_config
from fpijax.analysis._gsa import GSAResult as GSAResult
from fpijax.analysis._gsa import gsa as gsa
from fpijax.analysis._identify import IdentifyResult as IdentifyResult
from fpijax.analysis._identify import identify as identify
from fpijax.io._results import load as load
from fpijax._run import RunResult as RunResult
from fpijax._run import run as run
from fpijax.analysis._sensitivity import SensitivityResult as SensitivityResult
from fpijax.analysis._sensitivity import sensitivity as sensitivity
from fpijax.batch._sweep import SweepResult as SweepResult
from fpijax.batch._sweep import sweep as sweep

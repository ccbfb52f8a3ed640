"""fpijax: which parameters of my model must I identify precisely?

Batched JAX simulations of a Fixed-Point-Iteration adaptive controller (backstepping
kinematic block + rotational or RFPT adaptive deformation), and the parameter-estimation-
error significance metrics built on it, for any plant declared as a :class:`Plant`.

    rank                             which parameters must I identify precisely?
    run, sweep, load                 one closed loop; a grid of them; read results back
    compare                          several runs or maps in one figure with shared axes
    sensitivity, identify, gsa       local derivatives; model fitting; global sensitivity
    identifiability                  can this experiment learn the parameters? (Fisher information)
    design                           which nominal makes them learnable? (optax, 2nd-order autodiff)
    Plant, Param, ClosedForm         declare a plant; register makes it a plant.type
    Law, Kinematic                   declare an adaptive law, a kinematic design (register)
    Nominal                          declare a nominal trajectory (or one from a function of t)
    write_report, render_report      a result as one self-contained HTML page
    diagnose, PlantError             check a declaration at its initial state (the doctor)
    NominalError                     a nominal from a function that is not C^r (a kink)
    LawError, KinematicError         a law or kinematic design the doctor refuses
"""

# plots (this line) and io (fpijax.io._results, whence ``load``) register how results are drawn,
# saved and read (fpijax._result), so every ``import fpijax...`` has them; neither imports
# JAX or matplotlib until a result is drawn or computed.
from fpijax import plots as plots
from fpijax._content import ContentChangedWarning as ContentChangedWarning
from fpijax._doctor import diagnose as diagnose
from fpijax._errors import ChunkWarning as ChunkWarning
from fpijax._errors import ConfigError as ConfigError
from fpijax._errors import DirectoryWarning as DirectoryWarning
from fpijax._errors import DistributedError as DistributedError
from fpijax._errors import DurationError as DurationError
from fpijax._errors import FiguresWarning as FiguresWarning
from fpijax._errors import KinematicError as KinematicError
from fpijax._errors import LawError as LawError
from fpijax._errors import LinkError as LinkError
from fpijax._errors import NominalError as NominalError
from fpijax._errors import OrderWarning as OrderWarning
from fpijax._errors import PlantError as PlantError
from fpijax._errors import PrecisionWarning as PrecisionWarning
from fpijax._errors import ResultsError as ResultsError
from fpijax._errors import YamlError as YamlError
from fpijax._kinematic import Kinematic as Kinematic
from fpijax._law import Law as Law
from fpijax._nominal import Nominal as Nominal
from fpijax._plant import ClosedForm as ClosedForm
from fpijax._plant import Param as Param
from fpijax._plant import Plant as Plant
from fpijax._registry import RedeclarationWarning as RedeclarationWarning
from fpijax._run_result import RunResult as RunResult
from fpijax._simulate import simulate as simulate
from fpijax._sweep_result import SweepResult as SweepResult
from fpijax._version import __version__ as __version__
from fpijax.analysis._design import design as design
from fpijax.analysis._design_result import DesignResult as DesignResult
from fpijax.analysis._gsa import GSAResult as GSAResult
from fpijax.analysis._gsa import gsa as gsa
from fpijax.analysis._identifiability import identifiability as identifiability
from fpijax.analysis._identifiability_result import (
    IdentifiabilityResult as IdentifiabilityResult,
)
from fpijax.analysis._identify import IdentifyResult as IdentifyResult
from fpijax.analysis._identify import identify as identify
from fpijax.analysis._rank import RankResult as RankResult
from fpijax.analysis._rank import rank as rank
from fpijax.analysis._sensitivity import SensitivityResult as SensitivityResult
from fpijax.analysis._sensitivity import sensitivity as sensitivity
from fpijax.batch._run import run as run
from fpijax.config._config import Config as Config
from fpijax.config._load import load_config as load_config
from fpijax.config._register import register as register
from fpijax.io._results import load as load
from fpijax.io._sweep_job import sweep as sweep
from fpijax.kinematics import kinematic_names as kinematic_names
from fpijax.laws import law_names as law_names
from fpijax.nominals import nominal_kinds as nominal_kinds
from fpijax.plants import plant_types as plant_types
from fpijax.plots._compare import compare as compare
from fpijax.report import render as render_report  # noqa: F401 (the facade name)
from fpijax.report import write_report as write_report

# isort: split
# The figures of every result: fpijax.plots registers them with fpijax._result.draw.
import fpijax.plots  # noqa: F401

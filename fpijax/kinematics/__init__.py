"""The shipped kinematic designs, one module each: ``backstepping`` (the paper's) and
``sliding`` (docs/method.md, Kinematic designs).

Each module declares one :class:`fpijax.Kinematic` as ``KINEMATIC``; they register on first
use (the registry below imports a module only when its name is first asked for).
"""

from fpijax._kinematic import Kinematic
from fpijax._registry import Registry, module_attribute

# The names fpijax ships, in the order ``controller.kinematic`` lists them.
SHIPPED = ("backstepping", "sliding")
ENTRY_POINT_GROUP = "fpijax.kinematics"

#: Shipped (imported on first use), registered in this process (``fpijax.register``) and
#: installed (entry points); one declaration a name, whichever source names it first.
KINEMATICS = Registry(
    "kinematic design", Kinematic, SHIPPED, module_attribute(__name__, "KINEMATIC"),
    ENTRY_POINT_GROUP,
)
DEFAULT = "backstepping"
get_kinematic = KINEMATICS.get
kinematic_names = KINEMATICS.names

"""The shipped nominal trajectories, one module each: vdp (the paper's), sine, approach.

Each module declares one :class:`fpijax.Nominal` as ``NOMINAL``; they register on first use
(the registry below imports a module only when its name is first asked for).
"""

from fpijax._nominal import Nominal
from fpijax._registry import Registry, module_attribute

# The names fpijax ships, in the order ``nominal.kind``'s choices list them.
SHIPPED = ("vdp", "sine", "approach")
ENTRY_POINT_GROUP = "fpijax.nominals"

#: Shipped (imported on first use), registered in this process (``fpijax.register``) and
#: installed (entry points); one declaration a name, whichever source names it first.
NOMINALS = Registry(
    "nominal", Nominal, SHIPPED, module_attribute(__name__, "NOMINAL"), ENTRY_POINT_GROUP
)
get_nominal = NOMINALS.get
nominal_kinds = NOMINALS.names

"""The shipped plants, one module each: two_mass (the paper's), duffing, arm2, bergman, and
the model forms arm2_no_coriolis and bergman_linear (docs/method.md, Model forms).

Each module declares one :class:`fpijax.Plant` as ``PLANT``; they register on first use
(the registry below imports a module only when its name is first asked for).
"""

from fpijax._plant import Plant
from fpijax._registry import Registry, module_attribute

# The names fpijax ships, in the order ``fpijax.plant_types()`` lists them.
SHIPPED = ("two_mass", "duffing", "arm2", "bergman", "arm2_no_coriolis", "bergman_linear")
ENTRY_POINT_GROUP = "fpijax.plants"

#: Shipped (imported on first use), registered in this process (``fpijax.register``) and
#: installed (entry points); one declaration a name, whichever source names it first.
PLANTS = Registry(
    "plant", Plant, SHIPPED, module_attribute(__name__, "PLANT"), ENTRY_POINT_GROUP
)
get_plant = PLANTS.get
plant_types = PLANTS.names

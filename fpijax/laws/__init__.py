"""The shipped adaptive laws, one module each: ``rotation`` (the paper's) and ``rfpt``.

Each module declares one :class:`fpijax.Law` as ``LAW``; they register on first use
(the registry below imports a module only when its name is first asked for).
"""

from fpijax._law import Law
from fpijax._registry import Registry, module_attribute

# The names fpijax ships, in the order ``controller.law`` lists them.
SHIPPED = ("rotation", "rfpt")
ENTRY_POINT_GROUP = "fpijax.laws"

#: Shipped (imported on first use), registered in this process (``fpijax.register``) and
#: installed (entry points); one declaration a name, whichever source names it first.
LAWS = Registry(
    "law", Law, SHIPPED, module_attribute(__name__, "LAW"), ENTRY_POINT_GROUP
)
get_law = LAWS.get
law_names = LAWS.names

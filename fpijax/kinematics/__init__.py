"""The shipped kinematic designs, one module each: ``backstepping`` (the paper's) and
``sliding`` (SPEC §9.1).

Each module declares one :class:`fpijax.Kinematic` as ``KINEMATIC``; they register on first
use (``fpijax._kinematic``'s registry imports a module only when its name is first asked for).
"""

# The names fpijax ships, in the order ``controller.kinematic`` lists them.
SHIPPED = ("backstepping", "sliding")

"""The shipped adaptive laws, one module each: ``rotation`` (the paper's) and ``rfpt``.

Each module declares one :class:`fpijax.Law` as ``LAW``; they register on first use
(``fpijax._law``'s registry imports a module only when its name is first asked for).
"""

# The names fpijax ships, in the order ``controller.law`` lists them.
SHIPPED = ("rotation", "rfpt")

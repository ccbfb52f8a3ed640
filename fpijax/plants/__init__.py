"""The shipped plants, one module each: two_mass (the paper's), duffing, arm2, bergman, and
the model forms arm2_no_coriolis and bergman_linear (SPEC §9.2).

Each module declares one :class:`fpijax.Plant` as ``PLANT``; they register on first use
(``fpijax._plant``'s registry imports a module only when its name is first asked for).
"""

# The names fpijax ships, in the order ``fpijax.plant_types()`` lists them.
SHIPPED = ("two_mass", "duffing", "arm2", "bergman", "arm2_no_coriolis", "bergman_linear")

"""The shipped nominal trajectories, one module each: vdp (the paper's), sine, approach.

Each module declares one :class:`fpijax.Nominal` as ``NOMINAL``; they register on first use
(``fpijax._nominal``'s registry imports a module only when its name is first asked for).
"""

# The names fpijax ships, in the order ``nominal.kind``'s choices list them.
SHIPPED = ("vdp", "sine", "approach")

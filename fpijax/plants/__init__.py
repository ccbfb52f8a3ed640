"""The shipped plants, one module each: two_mass (the paper's), duffing, arm2, bergman.

Each module declares one :class:`fpijax.Plant` as ``PLANT``; they register on first use.
"""

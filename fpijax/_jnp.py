"""``jnp``, imported on first use, so that plant declarations cost no JAX import.

Plant modules are read to validate a config and to answer ``fpijax keys`` and ``--help``;
their vector fields run only inside the jitted engine, where JAX is loaded anyway.
"""


class _LazyJaxNumpy:
    def __getattr__(self, name):
        import jax.numpy

        return getattr(jax.numpy, name)


jnp = _LazyJaxNumpy()

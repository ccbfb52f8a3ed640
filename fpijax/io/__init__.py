"""fpijax.io."""

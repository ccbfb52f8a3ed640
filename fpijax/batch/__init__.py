"""fpijax.batch."""

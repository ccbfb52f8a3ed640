"""fpijax.plants."""

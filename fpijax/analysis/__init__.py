"""fpijax.analysis."""

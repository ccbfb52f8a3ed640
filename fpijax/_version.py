"""The version of fpijax, at the bottom of every import chain (manifests and chunk plans
record it; the package re-exports it as ``fpijax.__version__``)."""

__version__ = "0.1.0"

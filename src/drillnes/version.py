"""The package's version (pyproject.toml's, which a test holds it to), at the bottom of the layers: every module
that writes it into its results imports it from here."""

__version__ = "0.1.0"

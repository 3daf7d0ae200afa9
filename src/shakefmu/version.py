"""The package version (a module of its own: every layer reads it, none imports the package root)."""
__version__ = "0.1.0"

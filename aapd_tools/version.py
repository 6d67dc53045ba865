"""The package version, in a module of its own so that stages import it without importing
the library surface of ``aapd_tools/__init__.py`` (which calls into them).
"""

__version__ = "0.1.0"

__all__ = ["__version__"]

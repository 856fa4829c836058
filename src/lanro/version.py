"""The toolkit's version (the same as ``pyproject.toml``'s), recorded in every dataset it writes."""

__version__ = "0.1.0"

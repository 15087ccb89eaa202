"""The library's version: one place, read by the package root, the cache keys and pyproject.toml."""

VERSION = "0.1.0"

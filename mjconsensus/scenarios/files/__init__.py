"""Shipped scenario files (package data): ``<name>.toml`` is the named scenario ``<name>``."""

"""The command line, the top layer: ``mjconsensus run | scenarios | show | topology | bench | compare``."""

from mjconsensus.cli.app import main

__all__ = ["main"]

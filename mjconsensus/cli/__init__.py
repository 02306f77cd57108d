"""The command line, the top layer: ``mjconsensus run | scenarios | show | topology | bench | compare``,
``sweep | sweep-report``."""

from mjconsensus.cli.app import main

__all__ = ["main"]

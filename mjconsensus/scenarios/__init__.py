"""Scenarios (layer 2): what a run simulates, and scenario files.

- :mod:`~mjconsensus.scenarios.types`: the scenario dataclasses (they do not import the loader).
- :mod:`~mjconsensus.scenarios.robot_effects`: what a physical arm and a real network add to a robot scenario.
- :mod:`~mjconsensus.scenarios.examples`: the paper's three examples built in Python.
- :mod:`~mjconsensus.scenarios.conditions`: :func:`check_conditions`, every theorem condition of a scenario.
- :mod:`~mjconsensus.scenarios.fields`: typed readers and :class:`ScenarioError`.
- :mod:`~mjconsensus.scenarios.sections`: one reader per section of a scenario file.
- :mod:`~mjconsensus.scenarios.loader`: TOML file or text to a validated scenario (:func:`load`).
- :mod:`~mjconsensus.scenarios.writer`: a scenario back to TOML (:func:`dumps`).
- ``files/``: the shipped scenario files.
"""

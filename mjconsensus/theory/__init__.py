"""The mathematics of the paper (layer 1): numpy and scipy only, nothing else of the package.

- :mod:`~mjconsensus.theory.graphs`: digraphs, Laplacians, unions, roots.
- :mod:`~mjconsensus.theory.schedules`: switching signals sigma(t) and the UJQSC check.
- :mod:`~mjconsensus.theory.topology`: the UJQSC report of a scenario, printed as ``mjconsensus topology`` prints it.
- :mod:`~mjconsensus.theory.gains`: gain design, Hurwitz/Schur, controllability, detectability.
- :mod:`~mjconsensus.theory.protocols`: the paper's four consensus protocols.
- :mod:`~mjconsensus.theory.robot`: the flexible-joint arm: parameters and feedback linearisation.
- :mod:`~mjconsensus.theory.conditions`: each sufficient condition of the theorems, as a check.
"""

"""Scenario-file texts that tests in several folders start from."""

CHAIN = """\
name = "chain-test"
duration = 0.2
dt = 0.01

[agent]
kind = "chain"
count = 3
order = 3

[gains]
a = [2.0, 3.0]

[[graphs]]
edges = [[2, 1]]

[[graphs]]
edges = [[3, 2, 0.5]]

[schedule]
kind = "periodic"
dwell = 0.05

[initial]
x = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.5, 0.0]]
"""

"""The thin runtime: loading generated code, scenarios, references, simulation, metrics, figures.

Nothing here imports sympy.
"""

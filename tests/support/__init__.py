"""Shared test helpers: independent oracles (truss, physical check, distances).

Imported as ``tests.support.<name>`` by the tests and the benchmarks; the
repository root is on ``sys.path`` (pytest's ``pythonpath``; ``python -m
benchmarks.<name>`` from the root).
"""

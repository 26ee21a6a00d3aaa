"""Speed benchmarks of fuzzy_impedance against the reference tools.

Run ``python -m benchmarks [--quick] [--out results.json]`` from the project
root (or ``fuzzy-impedance bench``). See :mod:`benchmarks.suite`.
"""

"""Benchmarks (run as scripts or ``python -m analysis.benchmarks.<name>``); results in reports/benchmarks/."""

"""Benchmarks (not collected by pytest): python -m benchmarks."""

"""Benchmarks of snake_pin and the path-following controller (see benchmarks/bench.py)."""

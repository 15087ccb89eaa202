"""Benchmarks: each measures slrs against a baseline run in the same process and prints the ratio."""

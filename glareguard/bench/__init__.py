"""Benchmarks: each prints a rich table and writes JSON."""

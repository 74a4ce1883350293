"""Benchmarks: scripts that print JSON, not timed tests."""

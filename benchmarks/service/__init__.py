"""Benchmarks of the web service and its viewer under load."""

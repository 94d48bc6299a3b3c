"""Benchmarks of the semantic-graph filter, its pose graph, scan matching, semantic layer, readers and metrics."""

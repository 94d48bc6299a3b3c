"""Benchmarks of narration: the parser, grounding and the fits of its parameters."""

"""Benchmarks of urban semantic communities (synthetic drives, CamVid, a million frames)."""

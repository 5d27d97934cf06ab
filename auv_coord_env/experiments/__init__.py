"""Experiments: the paper reproduction and benchmarks."""

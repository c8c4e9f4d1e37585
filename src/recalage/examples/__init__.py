"""Bundled examples: the paper's beam, and generators of synthetic test cases."""

from .registry import Example, load_example

__all__ = ["Example", "load_example"]

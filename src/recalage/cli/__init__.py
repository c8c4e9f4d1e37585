"""Command-line interface (thin: parsing and printing; the work is in the library)."""

from .main import main

__all__ = ["main"]

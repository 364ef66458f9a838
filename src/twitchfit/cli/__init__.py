"""The ``twitchfit`` command line: :func:`main` is the entry point."""
from .main import main

__all__ = ["main"]

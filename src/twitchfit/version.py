"""The installed twitchfit's version, ``__version__`` (``0.0.0+unknown`` in a source tree that is
not installed)."""
from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("twitchfit")
except PackageNotFoundError:  # pragma: no cover - running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

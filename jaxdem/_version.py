"""The installed version of jaxdem (from the package metadata)."""

import importlib.metadata

try:
    __version__ = importlib.metadata.version("jaxdem")
except importlib.metadata.PackageNotFoundError:  # pragma: no cover - not installed
    __version__ = "0.0.0"

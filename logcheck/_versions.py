"""Versions of logcheck and its dependencies, recorded in every output."""

from __future__ import annotations

import platform
from importlib import metadata

_PACKAGES = ("numpy", "scipy", "pandas", "matplotlib", "pymavlink", "typer")


def versions() -> dict[str, str | None]:
    """Return ``{"logcheck": ..., "python": ..., "numpy": ..., ...}`` (None if a package is missing)."""
    from logcheck import __version__

    out: dict[str, str | None] = {"logcheck": __version__, "python": platform.python_version()}
    for name in _PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out

"""Where the project's files are: the shipped assets and the user's cache.

Assets (label tables, the shipped checkpoints and their cards) are looked up, first match wins:

1. ``$SSOMOTION_ASSETS``, a folder the user sets (laid out like the repository's ``assets/``);
2. the package data ``ssomotion/assets`` that a wheel carries (read through
   :mod:`importlib.resources`; the build copies the repository's ``assets/`` there);
3. the checkout's top-level ``assets/`` (an editable install or a plain clone).

The cache (the built-in mannequin, the evaluation corpus) is ``$SSOMOTION_CACHE``, else
``~/.cache/ssomotion``.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

#: Environment variable naming an assets folder that replaces the shipped one.
ENV_ASSETS = "SSOMOTION_ASSETS"
#: Environment variable naming the cache root.
ENV_CACHE = "SSOMOTION_CACHE"
#: The checkout's assets folder (next to the ``ssomotion`` package in the repository).
CHECKOUT_ASSETS = Path(__file__).resolve().parents[1] / "assets"


def packaged_assets() -> Path | None:
    """The wheel's ``ssomotion/assets`` folder, or None when the package carries none."""
    folder = resources.files("ssomotion") / "assets"
    return Path(str(folder)) if folder.is_dir() else None


def assets_dir() -> Path:
    """The assets folder in use (``$SSOMOTION_ASSETS``, else the package data, else the checkout's)."""
    env = os.environ.get(ENV_ASSETS)
    if env:
        return Path(env).expanduser()
    return packaged_assets() or CHECKOUT_ASSETS


def asset_path(relative: str) -> Path:
    """``relative`` (e.g. ``"checkpoints/ssomotion_small_control.pt"``) inside :func:`assets_dir`;
    the file need not exist (callers say what is missing)."""
    return assets_dir() / relative


def cache_dir(*parts: str) -> Path:
    """``$SSOMOTION_CACHE`` (else ``~/.cache/ssomotion``) joined with ``parts``; not created."""
    root = os.environ.get(ENV_CACHE)
    return (Path(root).expanduser() if root else Path.home() / ".cache" / "ssomotion").joinpath(*parts)

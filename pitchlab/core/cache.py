"""Where pitchlab keeps what it can rebuild: the user's cache folder.

``$PITCHLAB_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/pitchlab``, else ``~/.cache/pitchlab``.
``$PITCHLAB_NO_CACHE`` (``1``) turns every cache off, in this process and the processes it starts
(``--no-cache`` sets it): what would be read from the cache is rebuilt, and nothing is written.
"""

from __future__ import annotations

import os
from pathlib import Path

CACHE_DIR_ENV = "PITCHLAB_CACHE_DIR"
NO_CACHE_ENV = "PITCHLAB_NO_CACHE"


def cache_dir() -> Path | None:
    """The cache folder (not created here), or None when the cache is off."""
    if os.environ.get(NO_CACHE_ENV, "") == "1":
        return None
    given = os.environ.get(CACHE_DIR_ENV, "")
    if given:
        return Path(given).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME", "")
    base = Path(xdg).expanduser() if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"
    return base / "pitchlab"


def disable_cache() -> str | None:
    """Turn the cache off for this process and those it starts from now on (``--no-cache``);
    returns the previous setting, for :func:`restore_cache`."""
    previous = os.environ.get(NO_CACHE_ENV)
    os.environ[NO_CACHE_ENV] = "1"
    return previous


def restore_cache(previous: str | None) -> None:
    """Put back the setting :func:`disable_cache` replaced."""
    if previous is None:
        os.environ.pop(NO_CACHE_ENV, None)
    else:
        os.environ[NO_CACHE_ENV] = previous

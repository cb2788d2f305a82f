"""What makes a result what it is: digests of files and of the code, and library versions.

A campaign's or a tuning's identity records these, so a resumed run can refuse to mix results
made from different inputs.
"""

from __future__ import annotations

import hashlib
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parents[1]
"""The installed ``pitchlab`` package folder (its ``*.py`` files are the code digest's input)."""


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes, for a campaign's identity."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def tree_digest(folder: Path, pattern: str, exclude: tuple = ()) -> str:
    """SHA-256 of the names and bytes of every file under ``folder`` matching ``pattern``."""
    h = hashlib.sha256()
    folder = Path(folder)
    for path in sorted(folder.rglob(pattern)):
        if "__pycache__" in path.parts or not path.is_file() or set(path.relative_to(folder).parts) & set(exclude):
            continue
        h.update(path.relative_to(folder).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def library_versions() -> dict:
    """Versions of what else shapes a run's numbers and files (JSBSim ships its engines)."""
    out = {}
    for name in ("jsbsim", "numpy", "scipy", "pandas", "pyarrow"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def code_digest() -> str:
    """SHA-256 of every ``*.py`` file of the installed package (names and bytes), but the bundled
    data's (``pitchlab/_bundled``: an installed wheel holds its folders' markers there)."""
    return tree_digest(PACKAGE_DIR, "*.py", exclude=("_bundled",))

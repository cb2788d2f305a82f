"""Where pitchlab's aircraft and scenarios live, and JSBSim's shipped engines and systems.

The project root is the folder holding ``aircraft/`` and ``scenarios/``: the checkout the
package was installed from in editable mode, or ``$PITCHLAB_ROOT``. Nothing is copied into
site-packages.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from pitchlab.core.errors import PitchlabError

AIRCRAFT_NAME = "c172x"
"""The default aircraft profile: pitchlab's own c172x model, in ``aircraft/c172x/``."""


def project_root() -> Path:
    """The folder with ``aircraft/`` and ``scenarios/``; PitchlabError if there is none."""
    env = os.environ.get("PITCHLAB_ROOT")
    root = Path(env) if env else Path(__file__).resolve().parents[2]
    if not (root / "aircraft").is_dir():
        where = "$PITCHLAB_ROOT" if env else "the package's parent folder"
        raise PitchlabError(f"aircraft folder not found: {root / 'aircraft'} ({where}); "
                            "install pitchlab from its checkout with 'pip install -e .' or set PITCHLAB_ROOT")
    return root


FILE_NAME_PATTERN = r"[A-Za-z0-9_][A-Za-z0-9_.-]*"
"""An aircraft or initial-conditions name: a file name in the aircraft folder, with no path
separator and no '..', so a scenario cannot name a file elsewhere on disk."""


def check_file_name(name: str, what: str) -> None:
    """PitchlabError unless ``name`` is a plain file name (:data:`FILE_NAME_PATTERN`); ``what``
    says where it was given, e.g. ``<use initialize=...>``."""
    if not (isinstance(name, str) and re.fullmatch(FILE_NAME_PATTERN, name) and ".." not in name):
        raise PitchlabError(f"{what}: {name!r} must name a file in the aircraft folder: letters, digits, "
                            "'_', '-' and '.', no path separator or '..'")


def aircraft_dir(root: Path | None = None, name: str = AIRCRAFT_NAME) -> Path:
    """``aircraft/NAME``; PitchlabError if NAME is not a plain name (:func:`check_file_name`) or
    NAME.xml is missing."""
    check_file_name(name, "aircraft")
    root = project_root() if root is None else root
    folder = root / "aircraft" / name
    if not (folder / f"{name}.xml").is_file():
        raise PitchlabError(f"aircraft {name!r} not found: {folder / (name + '.xml')} does not exist")
    return folder


def scenarios_dir(root: Path | None = None) -> Path:
    return (project_root() if root is None else root) / "scenarios"


def jsbsim_data_dir() -> Path:
    """The jsbsim wheel's data folder (engines, systems, its own aircraft)."""
    import jsbsim

    return Path(jsbsim.get_default_root_dir())


def portable_path(path: Path, root: Path | None = None) -> str:
    """``path`` relative to the project root when it lies inside it (so results name the same
    file the same way in any checkout), else as given."""
    path = Path(path)
    try:
        base = project_root() if root is None else root
        return str(path.resolve().relative_to(base.resolve()))
    except (ValueError, PitchlabError):
        return str(path)

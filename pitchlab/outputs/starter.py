"""``pitchlab init DIR``: a starting folder for a new user, on pitchlab's search path.

It holds an example scenario, an example aircraft profile (the bundled c172p's, overlaying the
jsbsim wheel's stock c172p, renamed ``my_c172p``), an example controller and a README of what
to edit (the templates are ``init_templates/`` beside this module). Nothing is written outside
DIR, and a DIR that is not empty is refused before anything is written.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.core.paths import project_root

TEMPLATES = Path(__file__).resolve().parent / "init_templates"
EXAMPLE_AIRCRAFT = "my_c172p"
"""The example profile's name (a copy of the bundled c172p profile)."""
EXAMPLE_BASE = "c172p"


def make_starter_folder(folder: Path) -> list[Path]:
    """Write the starting folder into ``folder`` (made if it does not exist; its parent must);
    return the files written. PitchlabError, before anything is written, for a ``folder`` that
    is a file, is not empty, or whose parent does not exist."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise PitchlabError(f"pitchlab init {folder}: it is a file; give a new or empty folder")
    if folder.is_dir() and any(folder.iterdir()):
        raise PitchlabError(f"pitchlab init {folder}: the folder is not empty; give a new or empty folder")
    if not folder.parent.is_dir():
        raise PitchlabError(f"pitchlab init {folder}: its parent folder {folder.parent} does not exist")
    base = project_root() / "aircraft" / EXAMPLE_BASE
    made = not folder.exists()
    written: list[Path] = []
    try:
        folder.mkdir(exist_ok=True)
        for source in sorted(TEMPLATES.rglob("*")):
            if source.is_file() and "__pycache__" not in source.parts:
                written.append(_copy(source, folder / source.relative_to(TEMPLATES)))
        aircraft = folder / "aircraft" / EXAMPLE_AIRCRAFT
        for source in sorted(base.iterdir()):
            if source.suffix in (".toml", ".xml"):
                written.append(_copy(source, aircraft / source.name))
        profile = aircraft / "pitchlab.toml"
        text = profile.read_text()
        profile.write_text(f"# {EXAMPLE_AIRCRAFT}: made by pitchlab init from the bundled {EXAMPLE_BASE} profile; edit me.\n"
                           + text.replace('description = "', f'description = "{EXAMPLE_AIRCRAFT}, a copy of: ', 1))
    except BaseException:
        if made:
            shutil.rmtree(folder, ignore_errors=True)
        else:
            for path in sorted(folder.iterdir()):
                shutil.rmtree(path, ignore_errors=True) if path.is_dir() else path.unlink(missing_ok=True)
        raise
    return written


def _copy(source: Path, target: Path) -> Path:
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(source, target)
    return target

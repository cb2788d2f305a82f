"""Where pitchlab's aircraft, scenarios and artefacts live, and JSBSim's shipped engines and systems.

The project root is a folder holding ``aircraft/``, ``scenarios/`` and ``artefacts/``:
``$PITCHLAB_ROOT`` if set; else the checkout the package runs from (an editable install, or
the source tree on ``sys.path``); else the data an installed wheel carries, read through
``importlib.resources`` (the package ``pitchlab._bundled``, :func:`bundled_root`).
"""

from __future__ import annotations

import os
import re
from importlib import resources
from pathlib import Path

from pitchlab.core.errors import PitchlabError

AIRCRAFT_NAME = "c172x"
"""The default aircraft profile: pitchlab's own c172x model, in ``aircraft/c172x/``."""


CHECKOUT = Path(__file__).resolve().parents[2]
"""The folder above the package: a source checkout when it holds ``pyproject.toml`` and ``aircraft/``."""
BUNDLE = "pitchlab._bundled"
"""The package an installed pitchlab's data lives in (setup.py maps the checkout's folders there)."""


def bundled_root() -> Path:
    """The folder holding the bundled ``aircraft/``, ``scenarios/`` and ``artefacts/``: the checkout
    the package runs from, or the installed package's data (``importlib.resources``)."""
    if (CHECKOUT / "pyproject.toml").is_file() and (CHECKOUT / "aircraft").is_dir():
        return CHECKOUT
    return Path(str(resources.files(BUNDLE)))


def project_root() -> Path:
    """The folder with ``aircraft/`` and ``scenarios/`` (``$PITCHLAB_ROOT``, else
    :func:`bundled_root`); PitchlabError if there is none."""
    env = os.environ.get("PITCHLAB_ROOT")
    root = Path(env) if env else bundled_root()
    if not (root / "aircraft").is_dir():
        where = "$PITCHLAB_ROOT" if env else "the installed package's data"
        raise PitchlabError(f"aircraft folder not found: {root / 'aircraft'} ({where}); set PITCHLAB_ROOT to a "
                            "folder with aircraft/ and scenarios/, or reinstall pitchlab")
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
    """The jsbsim wheel's data folder (engines, systems, its own aircraft): its package folder.

    ``jsbsim.get_default_root_dir()`` finds it only in this interpreter's site folders; a jsbsim
    reached another way (``PYTHONPATH``, a ``.pth`` line) carries the same folders beside its
    ``__init__.py``, which is where that function points when it succeeds."""
    import jsbsim  # here, not at the top: the core layer imports without loading JSBSim

    folder = Path(jsbsim.__file__).resolve().parent
    if (folder / "engine").is_dir() and (folder / "systems").is_dir():
        return folder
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


PATH_VARIABLE = "PITCHLAB_PATH"
"""The user's own data folders, searched before the bundled ones (``os.pathsep``-separated; the
CLI's ``--path DIR`` puts DIR first). Each may hold ``aircraft/NAME/pitchlab.toml`` profiles and
``scenarios/`` (scenarios, sweeps, design sets), laid out as the bundled ones are."""
BUNDLED = "bundled"
"""The origin of what the installed package (or the checkout) ships."""


def user_folders() -> list[Path]:
    """The folders of ``$PITCHLAB_PATH``, in order (empty entries ignored)."""
    return [Path(p).expanduser() for p in os.environ.get(PATH_VARIABLE, "").split(os.pathsep) if p.strip()]


def data_roots(root: Path | None = None) -> list[tuple[Path, str]]:
    """Where names are looked up, in order, as (folder, origin): ``root`` alone when given (or
    ``$PITCHLAB_ROOT``); else the user's folders (:func:`user_folders`), then the bundled root.
    The first folder that has a name wins: a user's ``c172x`` profile or ``thesis_12p5deg_bench``
    scenario hides the bundled one (``pitchlab list`` shows each entry's origin)."""
    if root is not None:
        return [(Path(root), str(root))]
    if os.environ.get("PITCHLAB_ROOT"):
        return [(project_root(), "$PITCHLAB_ROOT")]
    return [*((folder, str(folder)) for folder in user_folders()), (project_root(), BUNDLED)]


def find_data(subfolder: str, file_name: str, root: Path | None = None) -> Path | None:
    """The first ``FOLDER/subfolder/file_name`` of :func:`data_roots` that exists (None: none)."""
    for folder, _ in data_roots(root):
        candidate = folder / subfolder / file_name
        if candidate.exists():
            return candidate
    return None


def data_entries(subfolder: str, pattern: str, root: Path | None = None) -> dict[str, tuple[Path, str]]:
    """Name (the file's stem) -> (path, origin) of every ``subfolder/pattern`` file of the data
    roots, the first root's winning where names collide."""
    out: dict[str, tuple[Path, str]] = {}
    for folder, origin in data_roots(root):
        where = folder / subfolder
        for path in sorted(where.glob(pattern)) if where.is_dir() else ():
            out.setdefault(path.stem, (path, origin))
    return out

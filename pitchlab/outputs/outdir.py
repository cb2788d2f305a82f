"""Output folders of ``fly``, ``tune`` and ``train-anfis``: checked before anything is made,
locked while a run writes there, and filled with a whole result set at once.

A run's output folder goes through three steps:

1. :func:`check_output_dir` refuses a folder that cannot take the results (a file, results
   already there without ``--force``, a name too long for the file system, no write
   permission), creating nothing;
2. :class:`OutputFolder` (a context manager) locks the folder for the run: an ``fcntl`` lock
   on a hidden file beside it (``.NAME-HASH.lock``), so a second run into the same folder is
   refused with a message; it checks the folder again under the lock;
3. :meth:`OutputFolder.commit` writes the result set into a hidden sibling folder
   (``.NAME-HASH.staging-XXXX``) and swaps it in: renamed onto the folder when that is absent
   or empty, exchanged with it atomically (Linux ``renameat2(RENAME_EXCHANGE)``) when it
   holds only results, and file by file (Ctrl-C held off) when it holds other files too. A
   failure while writing (a full disk, Ctrl-C during plotting) leaves the folder as it was.

Lock file, staging folders and any folders made for the lock are removed when the run ends;
staging folders left by a killed run are removed by the next run into the same folder.
"""

from __future__ import annotations

import ctypes
import errno
import fcntl
import hashlib
import os
import shutil
import signal
import tempfile
from contextlib import contextmanager
from pathlib import Path

from pitchlab.core.errors import PitchlabError
from pitchlab.core.names import is_plain_file_name

NAME_MAX_FALLBACK = 255
RESULTS = Path("results")
"""Where output folders go when ``--out`` is not given (relative to the working folder)."""
"""Longest file name assumed when the file system does not say (``os.pathconf``)."""
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _nearest_existing(path: Path) -> Path:
    while not os.path.lexists(path) and path != path.parent:
        path = path.parent
    return path


def _name_max(path: Path) -> int:
    try:
        return int(os.pathconf(_nearest_existing(path), "PC_NAME_MAX"))
    except (OSError, ValueError):
        return NAME_MAX_FALLBACK


def results_folder(name: str) -> Path:
    """``results/NAME``, a default output folder; PitchlabError (one line) unless ``name`` is one
    folder name (no path separator, not ``.`` or ``..``), so it cannot lead outside ``results/``.
    The names it is made of are checked where they are registered (:mod:`pitchlab.core.names`);
    this is the last guard."""
    if not is_plain_file_name(name):
        raise PitchlabError(f"default output folder {name!r} would not be a folder inside {RESULTS}/; "
                            "give --out")
    return RESULTS / name


def check_output_dir(out: Path, force: bool, result_files) -> None:
    """PitchlabError if ``out`` cannot take ``result_files``; creates and changes nothing.

    Refused: a result file name that is not one file name in the folder (a path separator,
    ``..``: it would land outside ``out``), a file in the way, results already there (unless
    ``force``), a name longer than the file system allows, a missing write permission on the
    folder or the nearest existing folder above it.
    """
    out = Path(out)
    outside = [name for name in result_files if not is_plain_file_name(name)]
    if outside:
        raise PitchlabError(f"output folder {out}: result file {outside[0]!r} would land outside it; "
                            "a result's name is one file name in its folder")
    target = Path(os.path.abspath(out))
    if target.name == "":
        raise PitchlabError(f"output folder {out}: results cannot go into the file-system root")
    longest = _name_max(target)
    for part in target.parts[1:]:
        if len(os.fsencode(part)) > longest:
            raise PitchlabError(f"--out: the folder name {part[:24]}... has {len(os.fsencode(part))} bytes; "
                                f"the file system allows {longest}")
    if target.exists() and not target.is_dir():
        raise PitchlabError(f"output folder {out} is a file")
    existing = [name for name in result_files if (target / name).exists()]
    if existing and not force:
        raise PitchlabError(f"output folder {out} already holds results ({', '.join(existing)}); "
                            "use --force to overwrite or choose another --out")
    above = _nearest_existing(target)
    if not above.is_dir():
        raise PitchlabError(f"output folder {out} is not writable: {above} is a file, not a folder")
    if not os.access(above, os.W_OK | os.X_OK):
        raise PitchlabError(f"output folder {out} is not writable: no write permission on {above}")


def _stem(target: Path) -> str:
    digest = hashlib.sha1(os.fsencode(target.name)).hexdigest()[:8]
    return f".{target.name[:64]}-{digest}"


def lock_path(out: Path) -> Path:
    """The lock file of output folder ``out`` (beside it)."""
    target = Path(os.path.abspath(out))
    return target.parent / f"{_stem(target)}.lock"


def _staging_prefix(target: Path) -> str:
    return f"{_stem(target)}.staging-"


@contextmanager
def _sigint_held():
    """Ctrl-C during the block is delivered after it (main thread only)."""
    caught: list = []
    try:
        previous = signal.signal(signal.SIGINT, lambda *_: caught.append(True))
    except ValueError:  # not the main thread: nothing to hold
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if caught:
            raise KeyboardInterrupt


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders atomically; False where the system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(b))


class OutputFolder:
    """Lock ``out`` for one run and write its result set at once (module docstring).

    Parameters
    ----------
    out : Path
        The output folder, as the user named it (messages show it so).
    force : bool
        Replace results already there.
    result_files : sequence of str
        The names of the set, to check for (and to replace) in ``out``.
    """

    def __init__(self, out: Path, force: bool, result_files):
        self.out = Path(out)
        self.target = Path(os.path.abspath(out))
        self.force = force
        self.result_files = tuple(result_files)
        self._lock_fd: int | None = None
        self._made: list[Path] = []

    def __enter__(self) -> "OutputFolder":
        check_output_dir(self.out, self.force, self.result_files)
        try:
            self._make_parents()
            self._acquire()
            check_output_dir(self.out, self.force, self.result_files)  # another run may have finished
            self._remove_stale_staging()
        except BaseException:
            self._release()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._release()

    def _make_parents(self) -> None:
        missing = []
        parent = self.target.parent
        while not parent.exists():
            missing.append(parent)
            parent = parent.parent
        for folder in reversed(missing):
            folder.mkdir()
            self._made.append(folder)

    def _acquire(self) -> None:
        path = lock_path(self.out)
        while True:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
                os.close(fd)
                who = f" (process {holder})" if holder else ""
                raise PitchlabError(f"output folder {self.out} is in use by another pitchlab run{who}; "
                                    "wait for it to finish or choose another --out") from None
            try:  # the holder before us may have removed the file after we opened it
                same = os.stat(path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
                self._lock_fd = fd
                return
            os.close(fd)

    def _release(self) -> None:
        if self._lock_fd is not None:
            try:
                os.unlink(lock_path(self.out))
            except OSError:
                pass
            os.close(self._lock_fd)  # unlinked before unlocking: a waiting run sees a new file
            self._lock_fd = None
        for folder in reversed(self._made):  # folders made for a run that wrote nothing
            try:
                folder.rmdir()
            except OSError:
                break
        self._made = []

    def _remove_stale_staging(self) -> None:
        prefix = _staging_prefix(self.target)
        for entry in self.target.parent.iterdir():
            if entry.name.startswith(prefix) and entry.is_dir():
                shutil.rmtree(entry, ignore_errors=True)

    def commit(self, write) -> list[Path]:
        """Call ``write(folder)`` to write the set into a staging folder, then swap it in;
        returns the paths of the files written (as under ``out``)."""
        if self._lock_fd is None:
            raise RuntimeError("OutputFolder.commit outside its with block")
        stage = Path(tempfile.mkdtemp(dir=self.target.parent, prefix=_staging_prefix(self.target)))
        try:
            umask = os.umask(0o022)
            os.umask(umask)
            os.chmod(stage, 0o777 & ~umask)
            write(stage)
            names = sorted(p.name for p in stage.iterdir())
            with _sigint_held():
                self._swap(stage, names)
        except BaseException:
            shutil.rmtree(stage, ignore_errors=True)
            raise
        self._made = []  # the folders now hold results: keep them
        return [self.out / name for name in names]

    def _swap(self, stage: Path, names: list[str]) -> None:
        target = self.target
        held = sorted(p.name for p in target.iterdir()) if target.is_dir() else []
        if not held:
            os.rename(stage, target)  # onto an absent or empty folder: the set appears at once
            return
        leftovers = [n for n in held if n not in self.result_files and not n.endswith(".tmp")]
        if not leftovers and _exchange(stage, target):
            shutil.rmtree(stage, ignore_errors=True)  # stage now holds the old results
            return
        for name in names:  # other files live there too: move the set in, file by file
            os.replace(stage / name, target / name)
        shutil.rmtree(stage, ignore_errors=True)

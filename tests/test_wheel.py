"""pitchlab as a package people install (issue 22): a wheel built from this checkout, installed
into a fresh virtual environment, lists, flies, compares and makes a starting folder from an
unrelated empty folder, with no PITCHLAB_ROOT and no checkout; its flight's metrics.json is
byte-identical to the editable install's."""

import importlib.util
from importlib.metadata import version
import os
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

CHECKOUT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="needs git to copy the checkout")


def _env(installed: bool) -> dict:
    """No PITCHLAB_ROOT or PITCHLAB_PATH; for the installed package no PYTHONPATH either (a source
    tree on it would shadow the wheel)."""
    return {k: v for k, v in os.environ.items()
            if not k.startswith("PITCHLAB_") and not (installed and k == "PYTHONPATH")}


def _can_build_here() -> bool:
    """Whether this environment can build the wheel itself (skipping the isolated build's own
    install of setuptools, a few seconds): a setuptools that meets pyproject.toml's
    ``setuptools>=68`` and, below 70.1 (which carries its own bdist_wheel), the wheel package."""
    try:
        major, minor = (int(x) for x in version("setuptools").split(".")[:2])
    except Exception:  # noqa: BLE001 - no setuptools, or a version we cannot read: build isolated
        return False
    return (major, minor) >= (68, 0) and ((major, minor) >= (70, 1) or importlib.util.find_spec("wheel") is not None)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel of this checkout's tracked files (a clean copy: nothing generated gets in)."""
    work = tmp_path_factory.mktemp("wheel")
    source = work / "src"
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=CHECKOUT,
                           capture_output=True, check=True).stdout.decode().split("\0")
    for name in filter(None, files):
        if (CHECKOUT / name).is_file():
            (source / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(CHECKOUT / name, source / name)
    isolation = ["--no-build-isolation"] if _can_build_here() else []
    built = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "--disable-pip-version-check",
                            *isolation, "-w", str(work / "dist"), str(source)], capture_output=True, text=True,
                           timeout=600)
    assert built.returncode == 0, built.stderr[-3000:]
    (found,) = (work / "dist").glob("pitchlab-*.whl")
    return found


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    """A fresh venv holding the wheel; its dependencies are this environment's (a .pth line),
    not the editable pitchlab, whose finder only a site folder's own .pth would install. This
    environment's pip installs into it (``--python``), so the venv needs no pip of its own."""
    env_dir = tmp_path_factory.mktemp("venv") / "v"
    venv.create(env_dir, with_pip=False)
    python = env_dir / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    ours = next(p for p in sys.path if p.endswith("site-packages"))
    Path(site, "outer_dependencies.pth").write_text(ours + "\n")
    done = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
                           "--quiet", "--disable-pip-version-check", str(wheel)], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return env_dir / "bin"


def _run(command, cwd, timeout=900):
    installed = command[0] != sys.executable
    result = subprocess.run(command, cwd=cwd, env=_env(installed), capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, (command, result.stdout[-2000:], result.stderr[-2000:])
    return result


def test_the_wheel_carries_the_data_and_no_tests_nor_generated_files(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    assert "pitchlab/_bundled/aircraft/c172x/c172x.xml" in names
    assert "pitchlab/_bundled/scenarios/thesis_12p5deg_aircraft.xml" in names
    assert "pitchlab/_bundled/scenarios/design_envelope.toml" in names
    assert any(n.startswith("pitchlab/_bundled/artefacts/aircraft/c172x/") for n in names)
    assert "pitchlab/outputs/init_templates/controllers/my_pid.py" in names
    assert not [n for n in names if n.startswith(("tests/", "bench/", "docs/")) or "__pycache__" in n
                or n.endswith(".pyc")]


def test_the_installed_package_runs_from_any_folder_and_flies_as_the_editable_one(installed, tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    listed = _run([str(installed / "pitchlab"), "list"], elsewhere).stdout
    assert "thesis_12p5deg_aircraft" in listed and "c172x" in listed and "bundled (" in listed
    assert "site-packages" in listed.splitlines()[0]  # the data come from the installed package

    command = ["fly", "thesis_12p5deg_aircraft", "--controller", "pid"]
    _run([str(installed / "pitchlab"), *command, "--out", "wheel"], elsewhere)
    _run([sys.executable, "-m", "pitchlab.cli", *command, "--out", "editable"], elsewhere)
    assert (elsewhere / "wheel" / "metrics.json").read_bytes() == (elsewhere / "editable" / "metrics.json").read_bytes()

    _run([str(installed / "pitchlab"), "compare", "thesis_12p5deg_bench", "--controllers", "pi,pid", "--seeds", "1",
          "--workers", "1", "--out", "cmp"], elsewhere)
    assert (elsewhere / "cmp" / "summary.csv").is_file() and (elsewhere / "cmp" / "report.html").is_file()

    _run([str(installed / "pitchlab"), "init", "mine"], elsewhere)
    _run([str(installed / "pitchlab"), "fly", "my_step_aircraft", "--path", "mine", "--controller",
          "mine/controllers/my_pid.py:MyPID", "--out", "mine-flight"], elsewhere)
    assert '"aircraft": "my_c172p"' in (elsewhere / "mine-flight" / "metrics.json").read_text()
    assert not list(Path(next(p for p in sys.path if p.endswith("site-packages"))).glob("results"))
    version = _run([str(installed / "pitchlab"), "--version"], elsewhere).stdout
    assert version.strip() == "pitchlab 0.1.0"

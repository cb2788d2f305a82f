"""Every ```python block of docs/extending.md runs.

A block preceded by ``<!-- file: PATH -->`` is written to PATH (in a temporary working folder)
instead of being executed; every other block is executed there, in order, each in a fresh
namespace (so a later block can use the files earlier ones wrote). A block whose first line reads
``# in pitchlab/PACKAGE/MODULE.py`` is executed in a copy of that module's namespace, its
registries (dicts) copied, so that the snippet's registration does not leak into other tests.
No block is skipped.
"""

from __future__ import annotations

import copy
import importlib
import os
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "extending.md"
_BLOCK = re.compile(r"(?:<!--\s*file:\s*(?P<file>\S+)\s*-->\s*\n)?```python\n(?P<code>.*?)```", re.S)
_IN_MODULE = re.compile(r"#\s*in\s+(?P<path>pitchlab/\S+)\.py\s*$")


def blocks() -> list[tuple[str | None, str, int]]:
    """(file or None, code, line) of every python block."""
    text = DOC.read_text()
    return [(m["file"], m["code"], text.count("\n", 0, m.start("code")) + 1) for m in _BLOCK.finditer(text)]


def test_the_doc_has_its_sections_and_python_blocks():
    text = DOC.read_text()
    for section in ("## A new controller", "## A new aircraft", "## A new plant", "## A new metric",
                    "## A new gyro preset"):
        assert section in text
    assert text.count("```python") == len(blocks()) >= 5
    assert any(f for f, _, _ in blocks())


def _namespace(code: str) -> dict:
    first = code.lstrip().splitlines()[0] if code.strip() else ""
    m = _IN_MODULE.match(first)
    if m is None:
        return {"__name__": "__extending_doc__"}
    module = importlib.import_module(m["path"].replace("/", "."))
    return {k: (copy.copy(v) if isinstance(v, dict) and not k.startswith("__") else v)
            for k, v in vars(module).items()}


def test_every_python_block_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv("PITCHLAB_USER_PLANTS", raising=False)
    ran = 0
    for file, code, line in blocks():
        if file is not None:
            path = tmp_path / file
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(code)
            continue
        try:
            exec(compile(code, f"{DOC}:{line}", "exec"), _namespace(code))
        except Exception as exc:  # noqa: BLE001 - name the block
            pytest.fail(f"docs/extending.md, block at line {line}: {type(exc).__name__}: {exc}")
        ran += 1
    assert ran >= 3 and os.getcwd() == str(tmp_path)

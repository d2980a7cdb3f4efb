"""Every ```python block of README.md (and of docs/**/*.md) runs as written.

Each block runs in a fresh namespace, in a temporary copy of the repository root's inputs
(``configs/``) as the working directory, with ``tempfile`` pointed into pytest's temporary
folder: what a block writes (``runs/...``, ``tempfile.mkdtemp()``) never lands in the
repository. A failure names the file and the line of the block; the traceback points at the
line of the file itself.
"""

from __future__ import annotations

import re
import shutil
import tempfile
import traceback
from pathlib import Path

import pytest

from .conftest import ROOT

#: What a block may read from the repository (copied; everything else is not there).
INPUTS = ("configs",)

_FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """``(line of the opening fence, code)`` of every ```python block of a Markdown file."""
    text = path.read_text(encoding="utf-8")
    return [(text.count("\n", 0, m.start()) + 1, m.group(1)) for m in _FENCE.finditer(text)]


def documents() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("**/*.md"))]


BLOCKS = [(doc, line, code) for doc in documents() for line, code in python_blocks(doc)]


def test_the_readme_has_python_blocks_and_the_python_section():
    readme = [b for b in BLOCKS if b[0].name == "README.md"]
    assert len(readme) >= 6
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.index("## Using it from Python")
    assert section < text.index("## The config"), "near the top, after the quick tour"
    assert any(line > text.count("\n", 0, section) for _, line, _ in readme)


def test_blocks_are_found_with_their_line_numbers(tmp_path):
    doc = tmp_path / "x.md"
    doc.write_text("text\n```python\na = 1\n```\n\n```sh\nls\n```\n```python\nb = 2\n```\n")
    assert python_blocks(doc) == [(2, "a = 1\n"), (9, "b = 2\n")]


@pytest.mark.parametrize("doc,line,code", BLOCKS,
                         ids=[f"{d.relative_to(ROOT)}:{n}" for d, n, _ in BLOCKS])
def test_python_block_runs_as_written(doc, line, code, tmp_path, monkeypatch):
    work = tmp_path / "repo"
    work.mkdir()
    for name in INPUTS:
        shutil.copytree(ROOT / name, work / name)
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    where = f"{doc.relative_to(ROOT)}:{line}"
    # padded so that the traceback's line numbers are the document's own
    compiled = compile("\n" * line + code, str(doc), "exec")
    try:
        exec(compiled, {"__name__": "__snippet__"})
    except Exception:
        pytest.fail(f"the ```python block at {where} fails as written:\n"
                    f"{traceback.format_exc()}", pytrace=False)

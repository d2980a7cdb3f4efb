"""The documentation runs as written: every code block of README.md and docs/**/*.md.

Rules (what a page may show, and how it is run):

* A fenced block tagged ``python``, ``bash``, ``sh``, ``shell`` or ``console`` is executed;
  every other tag (``text``, ``yaml``, none) is shown, not run. Commands that cannot run in a
  test (set-up such as ``make``, ``pip install``, ``git clone``, ``source``; a real PRISM,
  a cluster, minutes of work) belong in a ``text`` block: a runnable shell block that starts a
  set-up command fails :func:`test_setup_commands_are_in_text_blocks`.
* Fences start at the beginning of a line (a runnable fence indented under a list item would
  be rendered differently on GitHub and by mkdocs; :func:`test_runnable_fences_are_not_indented`).
* A page is one session: its blocks run in order, in one temporary folder that holds a copy
  of ``configs/`` and an empty ``docs/img/``, so a later block may use what an earlier one
  wrote (``runs/di``), and nothing lands in the repository.
* ``python`` blocks run in a fresh namespace each, in this process, with ``tempfile``
  pointed into the session's scratch folder. Tracebacks carry the page's own line numbers.
* Shell blocks run with ``bash -e -o pipefail`` and the venv's ``bin/`` first on PATH (its
  ``mtimdp`` and ``python``); ``console`` blocks run the lines after ``$ `` (continued by a
  trailing backslash) and ignore the rest (the output shown). Every block must exit 0.
* ``yaml`` blocks (config fragments) are shown, not run, but must parse.

Also here: docs/configuration.md is what ``mtimdp_cli.config_reference.render()`` generates,
and the README keeps its front-page shape (length, the benchmark-table markers, links).
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

import pytest

from mtimdp_cli import config_reference

from .conftest import ROOT

RUNNABLE = {"python", "bash", "sh", "shell", "console"}
SHELL = RUNNABLE - {"python"}
SETUP = re.compile(r"^\s*(make|pip|pip3|git|source|sudo|apt|apt-get|conda|cd\s+/)\b", re.M)
INPUTS = ("configs",)
BIN = Path(sys.executable).parent
BLOCK_TIMEOUT = 300

_FENCE = re.compile(r"^```([A-Za-z0-9_+-]*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
_INDENTED = re.compile(r"^[ \t]+```(" + "|".join(sorted(RUNNABLE)) + r")\b", re.M)


def code_blocks(path: Path) -> list[tuple[int, str, str]]:
    """``(line of the opening fence, tag, code)`` of every fenced block of a Markdown file."""
    text = path.read_text(encoding="utf-8")
    return [(text.count("\n", 0, m.start()) + 1, m.group(1).lower(), m.group(2))
            for m in _FENCE.finditer(text)]


def documents() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("**/*.md"))]


def runnable(path: Path) -> list[tuple[int, str, str]]:
    return [b for b in code_blocks(path) if b[1] in RUNNABLE]


def console_commands(code: str) -> str:
    """The commands of a ``console`` block: lines after ``$ `` and their continuations."""
    out, cont = [], False
    for line in code.splitlines():
        if cont or line.startswith("$ "):
            out.append(line if cont else line[2:])
            cont = line.rstrip().endswith("\\")
    return "\n".join(out) + "\n"


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTHONPATH", None)
    return env


def _run_shell(code: str, work: Path, where: str) -> None:
    proc = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", code], cwd=work, env=_env(),
                          capture_output=True, text=True, timeout=BLOCK_TIMEOUT)
    if proc.returncode != 0:
        pytest.fail(f"the shell block at {where} exits {proc.returncode}:\n{code}\n"
                    f"--- stdout\n{proc.stdout[-3000:]}\n--- stderr\n{proc.stderr[-3000:]}",
                    pytrace=False)


def _run_python(code: str, line: int, doc: Path, where: str) -> None:
    # padded so that the traceback's line numbers are the document's own
    compiled = compile("\n" * (line) + code, str(doc), "exec")
    try:
        exec(compiled, {"__name__": "__snippet__"})
    except Exception:
        pytest.fail(f"the python block at {where} fails as written:\n{traceback.format_exc()}",
                    pytrace=False)


def _session(tmp_path: Path) -> tuple[Path, Path]:
    work = tmp_path / "work"
    work.mkdir()
    for name in INPUTS:
        shutil.copytree(ROOT / name, work / name)
    (work / "docs" / "img").mkdir(parents=True)
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    return work, scratch


DOCS = [d for d in documents() if runnable(d)]


@pytest.mark.parametrize("doc", DOCS, ids=[str(d.relative_to(ROOT)) for d in DOCS])
def test_every_block_of_the_page_runs(doc, tmp_path, monkeypatch):
    work, scratch = _session(tmp_path)
    monkeypatch.chdir(work)
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    for line, tag, code in runnable(doc):
        where = f"{doc.relative_to(ROOT)}:{line}"
        start = time.perf_counter()
        if tag == "python":
            _run_python(code, line, doc, where)
        else:
            _run_shell(console_commands(code) if tag == "console" else code, work, where)
        print(f"{where} ({tag}): {time.perf_counter() - start:.2f} s")


def test_setup_commands_are_in_text_blocks():
    bad = [f"{d.relative_to(ROOT)}:{line}" for d in documents()
           for line, tag, code in runnable(d)
           if tag in SHELL and SETUP.search(console_commands(code) if tag == "console" else code)]
    assert not bad, f"set-up commands belong in ```text blocks: {bad}"


def test_runnable_fences_are_not_indented():
    bad = [f"{d.relative_to(ROOT)}:{d.read_text(encoding='utf-8').count(chr(10), 0, m.start()) + 1}"
           for d in documents() for m in _INDENTED.finditer(d.read_text(encoding="utf-8"))]
    assert not bad, f"indented runnable fences (not collected): {bad}"


def test_yaml_blocks_parse():
    import yaml
    bad = []
    for d in documents():
        for line, tag, code in code_blocks(d):
            if tag in ("yaml", "yml"):
                try:
                    yaml.safe_load(code)
                except yaml.YAMLError as exc:
                    bad.append(f"{d.relative_to(ROOT)}:{line}: {exc}")
    assert not bad, bad


def test_blocks_are_found_with_their_tags_and_lines(tmp_path):
    doc = tmp_path / "x.md"
    doc.write_text("text\n```python\na = 1\n```\n\n```text\nmake run\n```\n"
                   "```console\n$ mtimdp --version \\\n  --help\nout\n$ ls\nout\n```\n")
    blocks = code_blocks(doc)
    assert [(b[0], b[1]) for b in blocks] == [(2, "python"), (6, "text"), (9, "console")]
    assert blocks[0][2] == "a = 1\n"
    assert console_commands(blocks[2][2]) == "mtimdp --version \\\n  --help\nls\n"
    assert [b[0] for b in runnable(doc)] == [2, 9]


def test_the_documentation_has_runnable_blocks():
    readme = runnable(ROOT / "README.md")
    assert any(tag == "python" for _, tag, _ in readme)
    assert any(tag in SHELL for _, tag, _ in readme)
    assert len([d for d in DOCS if d.parent.name == "docs"]) >= 6


# --- the configuration reference ---------------------------------------------------------

def test_the_configuration_reference_is_generated_from_the_schema():
    page = ROOT / "docs" / "configuration.md"
    assert page.read_text(encoding="utf-8") == config_reference.render(), (
        "docs/configuration.md is stale: run "
        "`python -m mtimdp_cli.config_reference docs/configuration.md`")


def test_the_configuration_reference_lists_every_key():
    from mtimdp_cli.config import LIST_SECTIONS, SCHEMA
    text = config_reference.render()
    for section, table in SCHEMA.items():
        for name in table:
            if section in LIST_SECTIONS:
                assert f"`{section}` (the list)" in text
            else:
                assert f"`{section + '.' if section else ''}{name}`" in text


def test_the_configuration_reference_command_writes_the_page(tmp_path):
    out = tmp_path / "configuration.md"
    assert config_reference.main([str(out)]) == 0
    assert out.read_text(encoding="utf-8") == config_reference.render()


# --- the README as a front page ----------------------------------------------------------

def test_the_readme_is_a_front_page():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    begin, end = "<!-- bench-table:begin -->", "<!-- bench-table:end -->"
    assert text.count(begin) == 1 and text.count(end) == 1
    assert text.index(begin) < text.index(end)
    # the generated table between the markers carries its measurement's date; the prose does not
    prose = text[:text.index(begin)] + text[text.index(end):]
    assert len(prose.splitlines()) <= 180, "about 150 lines; the rest belongs in docs/"
    assert re.search(r"UTC|\bissue \d+", prose, re.I) is None, "no run history on the front page"


#: Pages of the guide that other parts of the project write.
ELSEWHERE = {"docs/benchmarks.md", "docs/uncertain.md"}
_LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


def test_relative_links_resolve():
    bad = []
    for doc in documents():
        for target in _LINK.findall(doc.read_text(encoding="utf-8")):
            if re.match(r"[a-z]+:", target):
                continue
            path = (doc.parent / target).resolve()
            rel = path.relative_to(ROOT).as_posix() if path.is_relative_to(ROOT) else target
            if not path.exists() and rel not in ELSEWHERE:
                bad.append(f"{doc.relative_to(ROOT)}: {target}")
    assert not bad, f"broken links: {bad}"


def test_the_picture_of_the_tour_is_committed():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    pictures = re.findall(r"!\[[^\]]*\]\((docs/img/[^)]+\.png)\)", text)
    assert pictures and all((ROOT / p).is_file() for p in pictures)

"""README and docs say what the code does: the README's `obm --help` block is the command's output,
the README fits its first screens, and no text points outside the repository or to this project's
issue tracker."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
START = "<!-- obm --help: generated; tests/test_readme.py checks it equals the output of `obm --help` -->"
END = "<!-- end obm --help -->"


def readme_help_block() -> str:
    text = (ROOT / "README.md").read_text()
    block = text[text.index(START) + len(START):text.index(END)].strip("\n")
    return "\n".join(line[4:] if line.startswith("    ") else line for line in block.split("\n")) + "\n"


def test_readme_help_block_is_the_output_of_obm_help():
    from obm_control.cli.main import top_help
    assert readme_help_block() == top_help(), (
        "README's obm --help block is stale; paste `obm --help` (indented 4 spaces) between its markers")


def test_readme_is_short_and_names_the_one_command():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 150
    first_screen = "\n".join(lines[:20])
    assert "**Use `obm`.**" in first_screen and "scripts/" in first_screen


def test_every_verb_in_the_block_exists_and_every_verb_is_in_the_block():
    from obm_control.cli.registry import VERBS
    listed = set(re.findall(r"^  (\S+(?: [a-z]\S*)?)\s{2,}", readme_help_block(), re.M))
    assert listed == {v.name for v in VERBS}


OUTSIDE = re.compile(r"\.\./shared|/work/|\b[Ii]ssue \d+|\bthis VM\b")


def test_docs_do_not_point_outside_the_repository():
    files = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
    hits = [f"{f.relative_to(ROOT)}:{i}: {line.strip()}" for f in files
            for i, line in enumerate(f.read_text().splitlines(), 1) if OUTSIDE.search(line)]
    assert hits == []


def test_paths_the_readme_names_exist():
    text = (ROOT / "README.md").read_text()
    paths = set(re.findall(r"`((?:docs|config|scripts|tests|ros2_ws)/[\w./-]+)`", text))
    paths |= set(re.findall(r"^    ((?:docs|config|scripts|tests|ros2_ws)/[\w./-]+)", text, re.M))
    missing = sorted(p for p in paths if "<" not in p and not (ROOT / p.rstrip("/")).exists())
    assert paths and missing == []

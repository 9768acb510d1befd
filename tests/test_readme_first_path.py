"""The README's first path: its command prints exactly the block the README shows."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from tools.cli.main import main

README = Path(__file__).resolve().parents[1] / "README.md"


def first_path_block(text: str) -> tuple[list[str], list[str]]:
    """(argv after ``walter``, expected stdout lines) of the ``console`` block under the
    README's "First path" heading."""
    section = re.search(r"^## First path.*?$(.*?)(?=^## )", text, re.M | re.S)
    assert section, "README.md has no '## First path' section"
    block = re.search(r"^```console\n(.*?)^```", section.group(1), re.M | re.S)
    assert block, "the First path section has no ```console block"
    prompt, *expected = block.group(1).splitlines()
    assert prompt.startswith("$ walter "), prompt
    return shlex.split(prompt[len("$ walter "):]), expected


def test_block_parsing():
    argv, expected = first_path_block(
        "## First path\ntext\n```console\n$ walter train --out 'a b'\nx\n y\n```\n## Next\n")
    assert argv == ["train", "--out", "a b"] and expected == ["x", " y"]


@pytest.mark.slow
def test_the_first_path_prints_what_the_readme_shows(tmp_path, monkeypatch, capsys):
    argv, expected = first_path_block(README.read_text())
    monkeypatch.chdir(tmp_path)            # --out runs/first lands in tmp_path
    assert main(argv) == 0
    assert capsys.readouterr().out.splitlines() == expected

"""The example in docs/topology.md and the modules' doctests run as written."""
from __future__ import annotations

import doctest
import importlib
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "topology.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_docs_have_an_example():
    assert BLOCKS


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_docs_example_runs_and_prints_what_it_says(index, capsys):
    exec(compile(BLOCKS[index], f"{DOC.name}[{index}]", "exec"), {})
    printed = capsys.readouterr().out.split()
    # the values the example's comments promise
    for line in BLOCKS[index].splitlines():
        stated = re.match(r"print\(round\(.*\)\)\s+# (-?[0-9.]+)", line.strip())
        if stated:
            assert stated.group(1) in printed, (line, printed)


@pytest.mark.parametrize("name", ["linking", "stats", "spacing"])
def test_module_doctests(name):
    module = importlib.import_module(f"wormenv.topology.{name}")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0 and result.failed == 0

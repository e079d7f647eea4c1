"""The examples in docs/meanfield.md and the modules' doctests run as written."""
from __future__ import annotations

import doctest
import importlib
import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[2] / "docs" / "meanfield.md"
MODULES = ["heads", "rotation", "winding", "tangling", "gait"]


def _blocks():
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def test_docs_have_examples():
    assert len(_blocks()) >= 3


@pytest.mark.parametrize("index", range(len(_blocks())))
def test_docs_example_runs(index, capsys):
    exec(compile(_blocks()[index], f"{DOC.name}[{index}]", "exec"), {})


@pytest.mark.parametrize("name", MODULES)
def test_module_doctests(name):
    module = importlib.import_module(f"wormenv.meanfield.{name}")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0

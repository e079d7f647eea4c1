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
    scope = {}
    exec(compile(_blocks()[index], f"{DOC.name}[{index}]", "exec"), scope)
    # what the examples say they show
    if "tangling_index(2.0, 1.09" in _blocks()[index]:
        assert scope["T"] > 2.0                      # "tangles (T > 2)"
    if "fit = estimate_gait(" in _blocks()[index]:
        fit = scope["fit"]
        assert abs(fit.alpha / scope["alpha"] - 1) < 0.1
        assert abs(fit.flip_rate / scope["lam"] - 1) < 0.1
        assert abs(fit.speed / scope["v"] - 1) < 0.1


@pytest.mark.parametrize("name", MODULES)
def test_module_doctests(name):
    module = importlib.import_module(f"wormenv.meanfield.{name}")
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0

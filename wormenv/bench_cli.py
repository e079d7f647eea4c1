"""``wormenv bench``: the benchmark scripts that have a command (a source checkout only).

    wormenv bench fidelity --quick        # benchmarks/speed_accuracy.py: the speed/accuracy trade

The benchmarks live in the repository's ``benchmarks/`` folder, which is not installed with the
package; the command finds it next to an editable install or a checkout on ``sys.path``.
"""
from __future__ import annotations

import importlib
import sys
from pathlib import Path


def _benchmark(name: str):
    """``benchmarks.<name>`` from the checkout this package runs from.

    The name ``benchmarks`` is not ours alone: torchrl 0.15 installs a top-level ``benchmarks``
    namespace folder into site-packages, which wins whenever the checkout is not first on
    ``sys.path`` (the ``wormenv`` console script run from any folder). So the module is taken
    from the checkout next to this package, and a foreign ``benchmarks`` is set aside first.
    """
    root = Path(__file__).resolve().parents[1]
    ours = root / "benchmarks"
    if not (ours / f"{name}.py").is_file():
        raise ValueError(f"wormenv bench needs a source checkout: benchmarks/{name}.py is not "
                         f"installed with the package (looked in {root})")
    loaded = sys.modules.get("benchmarks")
    if loaded is not None and str(ours) not in [str(Path(p).resolve())
                                                for p in getattr(loaded, "__path__", [])]:
        for key in [k for k in sys.modules if k == "benchmarks" or k.startswith("benchmarks.")]:
            del sys.modules[key]
    if str(root) not in sys.path[:1]:
        sys.path.insert(0, str(root))
    module = importlib.import_module(f"benchmarks.{name}")
    if Path(module.__file__).resolve().parent != ours:
        raise ValueError(f"benchmarks.{name} resolved to {module.__file__}, not to {ours}")
    return module


def _refusal(message: str):
    def refuse(args):
        raise ValueError(message)
    return refuse


def register(subparsers) -> None:
    p = subparsers.add_parser("bench", help="run a benchmark (needs a source checkout)",
                              description="Benchmarks of the simulator (benchmarks/*.py).")
    sub = p.add_subparsers(dest="benchmark", metavar="BENCHMARK")
    f = sub.add_parser(
        "fidelity", help="the speed/accuracy trade: each numerical and model knob against a "
                         "converged reference (benchmarks/speed_accuracy.py; resumable)",
        description="Each knob of the Fidelity against the converged paper model, on the same "
                    "seeds: CPU time per simulated second, head speed, mean |dT_c|, pass-through "
                    "events, energy drift, 30-worm verdicts. Results are cached per run in "
                    "--out; a rerun continues. Writes a CSV, a Markdown table and a Pareto plot.")
    try:
        module = _benchmark("speed_accuracy")
    except ValueError as exc:       # an installed package without benchmarks/: say so when used
        missing = str(exc)
        f.add_argument("rest", nargs="*")
        f.set_defaults(func=_refusal(missing))
    else:
        module.add_arguments(f)
        f.set_defaults(func=module.run_from_args)
    p.set_defaults(func=lambda args: p.print_help() or 2)

"""Run every benchmark in turn and print its table (``make bench``).

Each ``benchmarks/bench_*.py`` has a ``main(argv)``; run one alone with
``python -m benchmarks.bench_topology`` and so on. The numbers quoted in the README come from
these scripts, with the machine and date they were measured on.
"""
from __future__ import annotations

import importlib
import platform
import sys
import time

MODULES = ("bench_topology", "bench_meanfield", "bench_kernels", "bench_sim", "bench_envs", "bench_vec",
           "bench_train", "bench_viewer", "bench_sweep")


def main(argv: list[str] | None = None) -> int:
    names = list(argv if argv is not None else sys.argv[1:]) or list(MODULES)
    print(f"# wormenv benchmarks on {platform.node()} ({platform.processor() or platform.machine()}), "
          f"{time.strftime('%Y-%m-%d %H:%M')}")
    for name in names:
        print(f"\n## {name}\n", flush=True)
        module = importlib.import_module(f"benchmarks.{name}")
        start = time.perf_counter()
        module.main([])
        print(f"({name}: {time.perf_counter() - start:.1f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

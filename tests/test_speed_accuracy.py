"""benchmarks/speed_accuracy.py (``wormenv bench fidelity``) on a tiny budget: it runs, writes the
documented CSV columns, the Markdown table and the Pareto plot, and a second run reuses its
cache. No timing is asserted (speed belongs to benchmarks)."""
from __future__ import annotations

import csv

import pytest

from benchmarks import speed_accuracy as sa
from wormenv.cli import main as cli_main

TINY = ["--rows", "reference", "paper", "--seeds", "0", "1", "--steps", "400",
        "--no-verdicts", "--no-progress"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("speed_accuracy")
    assert cli_main(["bench", "fidelity", "--out", str(out), *TINY]) == 0
    with open(out / "speed_accuracy.csv") as fh:
        rows = {r["row"]: r for r in csv.DictReader(fh)}
    return out, rows


def test_writes_the_documented_columns_table_and_plot(run):
    out, rows = run
    with open(out / "speed_accuracy.csv") as fh:
        assert tuple(next(csv.reader(fh))) == sa.CSV_COLUMNS
    assert set(rows) == {"reference", "paper"}
    assert (out / "speed_accuracy_pareto.png").read_bytes()[:4] == b"\x89PNG"
    table = (out / "speed_accuracy.md").read_text()
    for name in rows:
        assert f"| {name} |" in table
    assert "Convergence" in table


def test_measures_of_a_row_against_the_reference(run):
    _, rows = run
    ref, paper = rows["reference"], rows["paper"]
    assert ref["status"] == paper["status"] == "ok"
    assert int(ref["seeds"]) == int(paper["seeds"]) == 2
    assert float(ref["dtc_mean_abs"]) == 0.0            # the reference against itself
    assert float(paper["dtc_mean_abs"]) >= 0.0 and float(paper["dtc_floor"]) >= 0.0
    # the drive moves the heads at tens of mm/s from the first steps (114 mm/s over the run)
    assert 20.0 < float(paper["head_speed"]) < 300.0
    assert float(paper["speedup_vs_paper"]) == 1.0
    # dt / 2 takes twice the steps: more CPU per simulated second than paper
    assert float(ref["cpu_per_sim_s"]) > float(paper["cpu_per_sim_s"]) > 0.0
    assert float(paper["pass_through_per_worm_s"]) >= 0.0
    # a sum of rises over the start's energy: finite, never negative (0 with soft walls; the
    # authors' projection walls of the paper preset do not conserve energy)
    assert 0.0 <= float(paper["energy_rise"]) < 1.0


def test_second_run_reuses_the_cache(run):
    out, _ = run
    before = {p.name: p.stat().st_mtime_ns for p in (out / "results").glob("*.json")}
    assert len(before) == 2 * 3                       # 2 rows x (2 seeds + the relaxation)
    assert sa.main(["--out", str(out), *TINY]) == 0
    after = {p.name: p.stat().st_mtime_ns for p in (out / "results").glob("*.json")}
    assert after == before


def test_report_of_an_empty_cache_writes_empty_outputs(tmp_path):
    # nothing run yet: the table has its header and no rows, the plot no points (it raised
    # a log-scale error before)
    assert sa.main(["--out", str(tmp_path), "--report-only"]) == 0
    assert "0 results" in (tmp_path / "speed_accuracy.md").read_text()
    assert (tmp_path / "speed_accuracy_pareto.png").read_bytes()[:4] == b"\x89PNG"


def test_bad_selection_names_the_choices(capsys):
    assert cli_main(["bench", "fidelity", "--rows", "bogus", "--report-only"]) == 2
    assert "rows must be" in capsys.readouterr().err
    with pytest.raises(ValueError, match="seeds must be"):
        sa.parse_seeds(["-1"])
    assert sa.parse_seeds(["0..2", "5,7"]) == [0, 1, 2, 5, 7]


def test_console_script_runs_outside_the_checkout(tmp_path):
    """The installed ``wormenv`` script, started from a folder that is not the checkout: every
    subcommand's parser is built (``bench`` imports benchmarks/), so a ``benchmarks`` package
    found elsewhere on the path (torchrl 0.15 installs one into site-packages) broke them all."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    script = Path(sys.executable).with_name("wormenv")
    exe = str(script) if script.is_file() else shutil.which("wormenv")
    if exe is None:
        pytest.skip("the wormenv console script is not installed in this environment")
    for argv in (["sweep", "--help"], ["bench", "fidelity", "--help"]):
        done = subprocess.run([exe, *argv], cwd=tmp_path, capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 0, done.stderr[-2000:]
        assert "usage:" in done.stdout
    done = subprocess.run([sys.executable, "-m", "wormenv", "sweep", "--help"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and "usage: wormenv sweep" in done.stdout, done.stderr[-2000:]

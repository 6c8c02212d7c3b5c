"""The README's main job: the paper reproduction writes its figures and the table with the paper's
figures beside ours, the paper's criterion holds in that table, it agrees with the committed
results within the results' tolerance (so a fresh clone's `make reproduce` on any CPU leaves
`git status` clean: the writers keep a file that agrees), and a rerun from scratch on the same
machine rewrites the same bytes."""
from pathlib import Path

import pandas as pd
import pytest
from PIL import Image

from planar_robot.result_files import files_agree
from studies.cli import main
from studies.report import TIMINGS

ROOT = Path(__file__).resolve().parent.parent


def files(root):
    """Every output file and its bytes, but the git-ignored timings."""
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and p.name != TIMINGS}


@pytest.mark.slow
def test_reproduce_writes_the_paper_validation_and_reruns_identically(tmp_path):
    out = tmp_path / "results"
    assert main(["reproduce", "--out", str(out), "--cache", str(tmp_path / "cache")]) == 0
    paper = out / "paper"
    for name in ("fig6_dx.png", "fig7_dy.png", "fig8_dphi.png", "fig9_tau1.png", "cases.csv", "summary.md",
                 "robot.png", "robot.gif", "deflection.png"):
        assert (paper / name).stat().st_size > 0, name
    assert "about 6 mm" in (paper / "summary.md").read_text()
    table = pd.read_csv(paper / "cases.csv").set_index("model")
    assert (table.status == "ok").all()
    assert "seconds" not in table.columns  # machine-dependent: in the git-ignored timings.csv
    assert (paper / TIMINGS).exists()
    assert table.loc["ked", "peak_dx"] < 0.10 and table.loc["ked", "peak_dy"] < 0.10
    small = pd.read_csv(out / "small_amplitude" / "cases.csv").set_index("model")
    assert max(small.loc["ked", f"{m}_{c}"] for m in ("peak", "l2") for c in ("dx", "dy", "dphi")) < 0.01
    index = (out / "README.md").read_text()
    assert "paper/summary.md" in index and "dy " in index  # the link and the headline discrepancy
    assert index.index("paper/robot.png") < index.index("| study |")  # the robot at the top
    with Image.open(paper / "robot.gif") as gif:
        assert gif.n_frames == 76  # 0 .. 1.5 s every 0.02 s
    assert (paper / "robot.gif").stat().st_size < 2e6
    with Image.open(paper / "robot.png") as png:
        assert "Software" not in png.info
    # the committed results are what the code computes today: a refactor may not move them. Compared
    # within the tolerance of planar_robot.result_files (one resolution of each number's column,
    # pictures by their pixels), not by bytes: another CPU's OpenBLAS kernels move the last bits
    for study in ("paper", "small_amplitude"):
        written, committed = files(out / study), files(ROOT / "results" / study)
        assert sorted(written) == sorted(committed), study
        assert [name for name in written if not files_agree(ROOT / "results" / study / name, out / study / name)] == [], study
    # a second run from an empty cache writes the same bytes: the same machine and inputs, so
    # nothing in a run (dates, order, randomness) may change a byte
    again = tmp_path / "again"
    assert main(["reproduce", "--out", str(again), "--cache", str(tmp_path / "cache2")]) == 0
    first, second = files(out), files(again)
    assert sorted(first) == sorted(second)
    assert [name for name in first if first[name] != second[name]] == []

"""The README's main job: the paper reproduction writes its figures and the table with the paper's
figures beside ours, and the paper's criterion holds in that table."""
import pandas as pd

from studies.cli import main


def test_reproduce_writes_the_paper_validation(tmp_path):
    out = tmp_path / "results"
    assert main(["reproduce", "--out", str(out), "--cache", str(tmp_path / "cache")]) == 0
    paper = out / "paper"
    for name in ("fig6_dx.png", "fig7_dy.png", "fig8_dphi.png", "fig9_tau1.png", "cases.csv", "summary.md"):
        assert (paper / name).stat().st_size > 0, name
    assert "about 6 mm" in (paper / "summary.md").read_text()
    table = pd.read_csv(paper / "cases.csv").set_index("model")
    assert (table.status == "ok").all()
    assert table.loc["ked", "peak_dx"] < 0.10 and table.loc["ked", "peak_dy"] < 0.10
    small = pd.read_csv(out / "small_amplitude" / "cases.csv").set_index("model")
    assert max(small.loc["ked", f"{m}_{c}"] for m in ("peak", "l2") for c in ("dx", "dy", "dphi")) < 0.01
    index = (out / "README.md").read_text()
    assert "paper/summary.md" in index and "dy " in index  # the link and the headline discrepancy

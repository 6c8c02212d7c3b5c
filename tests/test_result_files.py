"""Committed results at the precision the models resolve (planar_robot.result_files): round-off
written as 0, a regeneration that agrees within the stated tolerance keeps a file's bytes, and a
real change rewrites it: for CSV tables, Markdown pages, TOML, pictures, and a whole study."""
import numpy as np
import pandas as pd
import pytest

from planar_robot.result_files import (DIGITS, ROUNDOFF_FLOOR, agree, column_resolution, pictures_agree, resolved,
                                       significant, table_text, write_picture, write_result, write_result_table)


def test_a_number_has_six_digits_and_a_column_s_round_off_is_zero():
    # the paper case's max_dx column: the flexible models' millimetres, exudyn-rigid's round-off
    column = np.array([4.1031669961e-03, 2.4633073359e-16, 1.2883139177e-07, -0.0, np.nan])
    assert column_resolution(column) == pytest.approx(1e-8)
    out = resolved(column)
    assert out[0] == 4.10317e-03 and out[1] == 0.0 and out[2] == 1.28831e-07  # the 3-PRR's keeps its digits
    assert np.signbit(out[3]) == False and np.isnan(out[4])  # noqa: E712  (-0 is written 0)
    # a column of round-off only (a rigid-only table) is 0 throughout: below the floor
    assert np.all(resolved(np.array([2.5e-16, 7.2e-16, -2.4e-14])) == 0.0)
    assert column_resolution(np.zeros(3)) == ROUNDOFF_FLOOR
    assert significant(0.0031234567891) == 0.00312346 and significant(2e-16) == 0.0
    assert DIGITS == 6


def test_a_table_is_written_at_its_resolution_without_the_last_bits():
    frame = pd.DataFrame({"case": ["base", "base"], "model": ["ked", "exudyn-rigid"],
                          "max_dx": [4.1031669961e-03, 2.4633073359e-16], "iterations": [3, 4]})
    assert table_text(frame) == "case,model,max_dx,iterations\nbase,ked,0.00410317,3\nbase,exudyn-rigid,0,4\n"


def paper_table(scale=1.0):
    values = np.array([[4.1031669961e-03, 9.5655203729e-02, 1.4693619247e-06], [4.0904573998e-03, 9.5849062657e-02, 1.2754448149e-06]])
    return pd.DataFrame({"model": ["ked", "exudyn-rigid"], **{c: v * scale for c, v in zip(["dx", "tau", "tau3"], values.T)}})


@pytest.mark.parametrize("change, kept", [(1e-11, True), (-4e-7, True), (3e-5, False), (-3e-4, False)])
def test_a_table_regenerated_within_the_tolerance_keeps_its_bytes_and_a_real_change_rewrites_it(tmp_path, change, kept):
    path = tmp_path / "cases.csv"
    write_result_table(path, paper_table())
    before = path.read_bytes()
    write_result_table(path, paper_table(1.0 + change))
    assert (path.read_bytes() == before) == kept
    if not kept:
        assert path.read_text() == table_text(paper_table(1.0 + change))


def test_a_rounding_flip_is_one_unit_and_agrees_two_units_do_not():
    old = "v,w\n0.00410317,1.3e-06\n0.0001,0.09566\n"
    assert agree(old, "v,w\n0.00410316,1.3e-06\n0.0001,0.09566\n", csv=True)  # one unit of 1e-8: a flip
    assert not agree(old, "v,w\n0.00410315,1.3e-06\n0.0001,0.09566\n", csv=True)  # two units: a change
    # the column's resolution, not the number's: 1.3e-06 in a column of 0.09566 is resolved to 1e-7
    assert agree(old, "v,w\n0.00410317,1.4e-06\n0.0001,0.09566\n", csv=True)
    assert not agree(old, "v,w\n0.00410317,1.5e-06\n0.0001,0.09566\n", csv=True)
    assert not agree(old, "v,w\n0.00410317,1.3e-06\n0.0001,0.09566\n0,0\n", csv=True)  # a row more
    assert not agree(old, old.replace("v,w", "v,x"), csv=True)  # the words are compared exactly


def test_a_page_agrees_by_its_table_columns_and_its_other_numbers_one_by_one(tmp_path):
    page = "# T\n\n| model | max_tau1 |\n|---|---|\n| ked | 0.09566 |\n| exudyn-rigid | 1.3e-06 |\n\nworst 0.69 %, 3 cases\n"
    assert agree(page, page.replace("1.3e-06", "1.4e-06"))  # within its column's resolution (1e-7)
    assert not agree(page, page.replace("0.09566", "0.09567"))  # a change in the 4th digit
    assert not agree(page, page.replace("0.69 %", "0.7 %")) and not agree(page, page.replace("3 cases", "4 cases"))
    assert agree("residual 0.00e+00 of it", "residual 3.10e-17 of it")  # round-off either way
    path = tmp_path / "summary.md"
    write_result(path, page)
    write_result(path, page.replace("1.3e-06", "1.4e-06"))
    assert path.read_text() == page
    write_result(path, page.replace("0.09566", "0.0957"))
    assert "0.0957 |" in path.read_text()


def test_a_named_column_is_resolved_to_its_stated_resolution():
    frame = pd.DataFrame({"robot": ["a", "b"], "f1_diff": [0.1859733, -0.0087431]})
    assert table_text(frame, resolutions={"f1_diff": 1e-4}) == "robot,f1_diff\na,0.186\nb,-0.0087\n"
    old, new = "robot,f1_diff\na,0.186\n", "robot,f1_diff\na,0.1861\n"
    assert agree(old, new, csv=True, resolutions={"f1_diff": 1e-4}) and not agree(old, new, csv=True)
    assert not agree(old, "robot,f1_diff\na,0.1862\n", csv=True, resolutions={"f1_diff": 1e-4})


def test_a_toml_value_agrees_within_one_unit_of_its_sixth_digit(tmp_path):
    toml = "[links]\nwidth = 0.00312346\nheight = 0.005\n"
    assert agree(toml, toml.replace("0.00312346", "0.00312345"))
    assert not agree(toml, toml.replace("0.00312346", "0.00312344"))
    assert not agree(toml, toml.replace("height", "depth"))


def _png(path, shift=0.0, noise=False):
    from studies.report import pyplot, save_figure

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(4, 3))
    t = np.linspace(0, 1, 400)
    ax.plot(t, np.sin(6 * t + shift) * (1 + (1e-11 if noise else 0.0)))
    fig.savefig(path, dpi=80, metadata={"Software": None})
    plt.close(fig)


def test_a_picture_is_kept_when_it_shows_the_same_and_replaced_when_a_line_moves(tmp_path):
    committed, same, moved = tmp_path / "a.png", tmp_path / "b.png", tmp_path / "c.png"
    _png(committed)
    _png(same, noise=True)
    _png(moved, shift=0.05)  # the curve moved by about a pixel
    assert pictures_agree(committed, same) and not pictures_agree(committed, moved)
    before = committed.read_bytes()
    write_picture(same, committed)
    assert committed.read_bytes() == before and not same.exists()
    write_picture(moved, committed)
    assert committed.read_bytes() != before and not moved.exists()


@pytest.mark.slow
def test_a_whole_study_keeps_its_files_under_round_off_and_rewrites_them_on_a_real_change(tmp_path, monkeypatch):
    """The models' responses moved by 1e-11 (what another CPU's kernels do) or by 5e-8 (rounding
    flips in the last digit) leave every file of a study's folder as it was; moved by 1e-3 (a
    change of the physics), the table and page change."""
    import studies.runner as runner
    from planar_robot.response import Response
    from studies.report import write_study
    from studies.study import study_from_dict

    study = study_from_dict({"name": "demo", "models": ["ked", "ked2", "rigid"], "reference": "ked2",
                             "base": {"trajectory": {"duration": 0.4}},
                             "sweep": {"grid": {"trajectory.frequency": [1.0, 2.0]}}})
    records = runner.run_study(study, tmp_path / "cache", jobs=1, progress=False)
    out = tmp_path / "out"
    write_study(study, records, out)
    files = {p.name: p.read_bytes() for p in out.iterdir() if p.name != "timings.csv"}
    assert {"cases.csv", "summary.md", "peak_errors.png", "discrepancy.png"} <= set(files)
    table = pd.read_csv(out / "cases.csv")
    rigid = table[table.model == "rigid"]
    # exactly 0, not the cache's 11 digits read back against the exact rigid moments (5e-12 N m)
    assert len(rigid) == 2 and (rigid[["max_dx", "max_dy", "max_dphi", "max_tau1"]].to_numpy() == 0).all()
    read = runner.read_response

    def moved(by):
        def response(path):
            r = read(path)
            return Response(r.t, r.dx * (1 + by), r.dy * (1 - by), r.dphi * (1 + by), r.tau * (1 + by), r.gauges)
        return response

    for by in (1e-11, 5e-8):
        monkeypatch.setattr(runner, "read_response", moved(by))
        write_study(study, records, out)
        assert {p.name: p.read_bytes() for p in out.iterdir() if p.name != "timings.csv"} == files, by
    # at 5e-8 some numbers flipped in their last digit: written afresh, the table differs, and is kept
    write_study(study, records, tmp_path / "fresh")
    assert (tmp_path / "fresh" / "cases.csv").read_bytes() != files["cases.csv"]
    monkeypatch.setattr(runner, "read_response", moved(1e-3))
    write_study(study, records, out)
    changed = [n for n, b in files.items() if (out / n).read_bytes() != b]
    assert "cases.csv" in changed and "summary.md" in changed


def test_a_table_of_numbers_is_written_without_pandas_with_the_bytes_pandas_writes():
    rng = np.random.default_rng(3)
    columns = {"t": np.linspace(0, 1.5, 9), "iteration": np.arange(9), "tau1": rng.normal(size=9) * 1e-3,
               "w": np.r_[np.nan, rng.normal(size=8)], "dx": np.r_[2.5e-16, 0.0, -0.0, rng.normal(size=6)]}
    assert table_text(columns) == table_text(pd.DataFrame(columns))
    assert table_text(columns, resolutions={"tau1": 1e-5}) == table_text(pd.DataFrame(columns), resolutions={"tau1": 1e-5})

"""Tests of r3lib.report: the results table of the intro and the README.

The README's table must be the one the chapters' stored values give: these values are glued
into the committed notebooks when the chapters run, and nbval checks that re-executing a
chapter reproduces them. So a change of a computed number fails nbval (stale notebook) or
this test (stale README, fix with `make readme`).
"""
import json

import pytest

from r3lib import report


def test_readme_table_is_the_one_the_chapters_stored():
    assert report.readme_is_current(), "README.md's results table is stale: run make readme"


def test_every_printed_result_has_a_stored_value():
    table = report.rows(report.book_values())
    assert len(table) == len(report.RESULTS) >= 30
    # the results the chapters reproduce to all printed digits
    verdicts = {r.quantity: r.verdict for r in table}
    assert verdicts["Table 1, tf, shooting"] == "same digits"
    assert verdicts["Table 3, min. energy, int u^2 *"] == "same digits"
    assert verdicts["Table 1, tf, 7 points"].startswith("differs")


def test_compare_at_the_papers_precision():
    r = report.Result("x", 0.49518904, 8, "k", "05_shooting")
    assert report.compare(r, 0.4951890358).verdict == "same digits"
    row = report.compare(r, 0.4951895)
    assert row.verdict == "differs (chapter 5)" and row.difference == "+4.6e-07"
    noted = report.Result("x", 0.330, 3, "k", "04_switching_structure", "not a grid point")
    assert report.compare(noted, 0.3343).verdict == "differs: not a grid point (chapter 4)"
    assert report.compare(noted, 0.3296).verdict == "same digits"


def test_ours_is_printed_to_the_digits_the_computation_determines():
    """The minimum-power motion's energy is known to POWER_CROSS_DECIMALS decimals: the table prints
    no more of it, and the verdict still compares at the paper's precision."""
    power_energy = next(r for r in report.RESULTS if r.key == "ch6_t3_3_1")
    assert power_energy.ours_decimals == report.POWER_CROSS_DECIMALS == 3
    row = report.compare(power_energy, 28.1631)
    assert row.ours == "28.163" and row.verdict.startswith("differs")
    assert report.compare(report.Result("x", 0.49518904, 8, "k", "05_shooting"), 0.4951890358).ours == "0.4951890358"


def _notebook(path, glued: dict):
    outputs = [{"output_type": "display_data", "metadata": {"scrapbook": {"name": k, "mime_prefix": report.GLUE_MIME[:-10]}},
                "data": {report.GLUE_MIME: v}} for k, v in glued.items()]
    outputs.append({"output_type": "stream", "name": "stdout", "text": "not glued"})
    path.write_text(json.dumps({"cells": [{"cell_type": "code", "outputs": outputs, "source": ""},
                                          {"cell_type": "markdown", "source": "text"}]}))


def test_glued_reads_numbers_and_skips_other_objects(tmp_path):
    _notebook(tmp_path / "a.ipynb", {"one": "0.5", "two": "12", "obj": "<Figure size 10x10>"})
    assert report.glued(tmp_path / "a.ipynb") == {"one": 0.5, "two": 12.0}


def test_missing_value_names_its_key():
    with pytest.raises(KeyError, match="ch9_nothing"):
        report.rows({}, (report.Result("x", 1.0, 1, "ch9_nothing", "09_x"),))


def test_readme_check_and_write(tmp_path, monkeypatch):
    book = tmp_path / "book"
    book.mkdir()
    values = {r.key: str(r.paper) for r in report.RESULTS}
    _notebook(book / "01.ipynb", values)
    readme = tmp_path / "README.md"
    readme.write_text(f"# title\n\n{report.BEGIN}\nold table\n{report.END}\n\nafter\n")
    assert not report.readme_is_current(readme, book)
    assert report.write_readme(readme, book)
    assert report.readme_is_current(readme, book)
    text = readme.read_text()
    assert text.startswith("# title\n") and text.endswith("\n\nafter\n")
    assert f"{len(report.RESULTS)} of {len(report.RESULTS)} printed results" in text
    assert not report.write_readme(readme, book)  # unchanged the second time


def test_readme_without_markers_is_refused(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text("no markers\n")
    with pytest.raises(ValueError, match="markers"):
        report.readme_is_current(readme, tmp_path)


def test_cli_rejects_an_unknown_command():
    with pytest.raises(SystemExit) as exc:
        report.main(["nonsense"])
    assert exc.value.code == 2

"""The chapters' table helpers."""
from r3lib.tables import magnitude, table


def test_table_is_github_markdown_with_cells_as_given():
    md = table([("a", "0.10"), ("b", "2")], ["name", "value"]).data
    assert md.splitlines()[0].replace(" ", "") == "|name|value|"
    assert "0.10" in md  # no number parsing: the printed digits stay


def test_magnitude_bounds_small_numbers():
    assert magnitude(0.0) == "0"
    assert magnitude(3.2e-13) == "< 1e-12"
    assert magnitude(-4e-9) == "< 1e-8"


def test_table_escapes_pipes_in_text_cells():
    md = table([("max |x|", 0.5)], ["a|b", "value"]).data
    assert r"max \|x\|" in md and r"a\|b" in md
    assert md.splitlines()[2].count("|") - md.splitlines()[2].count(r"\|") == 3  # two columns, three separators


def test_magnitude_floor_keeps_round_off_text_stable():
    from r3lib.tables import magnitude

    assert magnitude(9.9e-13) == "< 1e-12" and magnitude(1.01e-12) == "< 1e-11"
    assert magnitude(9.9e-13, 1e-10) == magnitude(1.01e-12, 1e-10) == "< 1e-10"
    assert magnitude(3e-9, 1e-10) == "< 1e-8"
    assert magnitude(3e-10, 1e-9) == magnitude(9e-10) == "< 1e-9"  # the floor reads as the bounds above it


def test_significant_keeps_the_determined_digits():
    from r3lib.tables import significant

    assert significant(6.645926155179824e-05, 3) == significant(6.645926155174479e-05, 3) == 6.65e-05
    assert significant(-0.00011050438818879664, 2) == -0.00011
    assert significant(0.0, 3) == 0.0 and significant(28.1630650852, 8) == 28.163065


def test_decade_above_is_the_bound_magnitude_prints():
    from r3lib.tables import decade_above

    assert decade_above(7.4e-5) == 1e-4 and decade_above(2.1e-11, 1e-9) == 1e-9 and decade_above(0.0) == 0.0
    assert magnitude(7.4e-5) == "< 1e-4" and magnitude(2.1e-11, 1e-9) == "< 1e-9"

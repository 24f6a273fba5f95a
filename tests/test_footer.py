"""Tests of r3lib.footer (the versions and run time at the end of each chapter page)."""
import platform
import time

from r3lib import footer


def test_versions_name_python_and_the_packages():
    v = footer.versions()
    assert list(v) == ["python", *footer.PACKAGES]
    assert v["python"] == platform.python_version()
    assert all(v[p] != "not installed" for p in footer.PACKAGES)


def test_footer_states_versions_and_a_growing_run_time():
    before = footer.elapsed()
    time.sleep(0.01)
    assert footer.elapsed() > before >= 0
    text = footer.footer().data
    assert text.startswith("*Computed with python ") and "casadi " in text and text.endswith(" s.*")
    assert "this page ran in" in text

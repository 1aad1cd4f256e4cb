"""The README's commands and examples are the ones that work."""
import doctest
import pathlib
import re

import matplotlib
import pytest

matplotlib.use("Agg")

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_readme_starts_with_the_two_commands_and_ci_runs_the_test_one():
    first = README.split("```")[1].strip().splitlines()
    assert first[0] == "bash"
    assert first[1].endswith("oddbands reproduce")
    test_cmd = first[2]
    assert "pytest" in test_cmd
    assert test_cmd in (ROOT / ".ci" / "run").read_text()


def test_readme_python_examples_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    blocks = re.findall(r"```python\n(.*?)```", README, flags=re.S)
    script = [b for b in blocks if not b.lstrip().startswith(">>>")]
    for code in script:
        exec(compile(code, "README", "exec"), {})
    assert (tmp_path / "bands.png").stat().st_size > 0
    docs = [b for b in blocks if b.lstrip().startswith(">>>")]
    parser = doctest.DocTestParser()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for i, code in enumerate(docs):
        runner.run(parser.get_doctest(code, {}, f"README[{i}]", "README.md", 0))
    assert runner.failures == 0 and runner.tries > 0


def test_readme_shows_the_honeycomb_moduli_as_computed():
    import oddbands as ob

    assert ob.cauchy_born(ob.honeycomb()).latex() in README


def test_readme_zigzag_threshold_is_edge_thresholds_and_printed_to_its_error():
    # the README's zigzag threshold is what edge_threshold computes for the semi-infinite
    # edge (widths 6, 12, 24 as the table says; a narrow bracket around it to keep this fast:
    # the threshold is the smallest crossing, which the default bracket (3, 6) finds too), and
    # it is printed with enough digits: the rounding (half a unit of the last digit) must not
    # exceed the stated error, and the value must lie within that error of the computed one
    import numpy as np
    import oddbands as ob

    row = re.search(r"\| zigzag \| ([0-9.]+) ± ([0-9.e+-]+) \|", README)
    assert row, "the README's threshold table has no zigzag row"
    text, err = row.group(1), float(row.group(2))
    value = float(text)
    half_ulp = 0.5 * 10.0 ** -len(text.split(".")[1])
    assert half_ulp <= err
    fig2 = lambda t: dict(k1=9.6, k2=0.4, ko1=t, ko2=-t / 6)  # noqa: E731
    thr = ob.edge_threshold(ob.honeycomb(), "zigzag", fig2, (3.8, 4.0), widths=(6, 12, 24), n_scan=3)
    assert abs(value - float(thr.value)) <= float(thr.error) + half_ulp
    assert np.isclose(float(thr.error), err, rtol=0.1)


@pytest.mark.slow
def test_readme_armchair_threshold_is_edge_thresholds():
    # ~2 min: the default widths (14, 28, 56) and the long-wavelength limit
    import oddbands as ob

    row = re.search(r"\| armchair \| ([0-9.]+) ± ([0-9.e+-]+) \|", README)
    assert row, "the README's threshold table has no armchair row"
    text, err = row.group(1), float(row.group(2))
    assert 0.5 * 10.0 ** -len(text.split(".")[1]) <= err
    fig2 = lambda t: dict(k1=9.6, k2=0.4, ko1=t, ko2=-t / 6)  # noqa: E731
    thr = ob.edge_threshold(ob.honeycomb(), "armchair", fig2, (3.0, 6.0))
    assert abs(float(text) - float(thr.value)) <= float(thr.error) + 0.5 * 10.0 ** -len(text.split(".")[1])
    assert abs(float(thr.error) - err) <= 0.1 * err

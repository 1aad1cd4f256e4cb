"""The README's commands and examples are the ones that work."""
import doctest
import pathlib
import re

import matplotlib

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

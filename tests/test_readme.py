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


def _code_texts():
    """The README's python blocks and every notebook's code cells, by source."""
    import json

    texts = {"README.md": "\n".join(re.findall(r"```python\n(.*?)```", README, flags=re.S))}
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(nb.read_text())["cells"]
        texts[nb.name] = "\n".join("".join(c["source"]) for c in cells if c["cell_type"] == "code")
    return texts


def test_the_api_tour_and_notebooks_use_every_front_door_name():
    import oddbands as ob

    code = "\n".join(_code_texts().values())
    unused = [n for n in ob.__all__ if not re.search(rf"\bob\.{n}\b", code)]
    assert not unused, f"front-door names that no README example or notebook uses: {unused}"


def test_examples_use_only_front_door_names_and_modules_at_the_top_level():
    # a deprecated top-level name warns (an error here): examples import it from its module
    import oddbands as ob

    for where, code in _code_texts().items():
        for name in set(re.findall(r"\bob\.([A-Za-z_]\w*)", code)):
            ok = name in ob.__all__ or (ROOT / "oddbands" / f"{name}.py").is_file() or (ROOT / "oddbands" / name).is_dir()
            assert ok, f"{where} uses ob.{name}: import it from its module (oddbands.{ob._DEPRECATED.get(name)})"


def test_readme_points_to_the_notebooks_the_architecture_and_says_how_long_things_take():
    assert "notebooks/" in README and (ROOT / "notebooks" / "README.md").is_file()
    assert "docs/ARCHITECTURE.md" in README and (ROOT / "docs" / "ARCHITECTURE.md").is_file()
    intro = README.split("## Five lines")[0]
    assert re.search(r"regenerates the figures into\s+`figures/` \(about \d+ (?:s\b|minutes?: ~\d+ s)", intro), \
        "how long `oddbands reproduce` takes"
    assert re.search(r"runs the test suite .*?about [\d.–]+ minutes?[,:]\s+(?:pytest )?[\d–]+ s", intro, flags=re.S), \
        "how long the test suite takes"


def test_architecture_names_every_public_module():
    # docs/ARCHITECTURE.md must match the code: each public module or subpackage is placed in
    # it (deprecated aliases, whose docstring says so, excepted)
    import ast

    doc = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    package = ROOT / "oddbands"
    names = [p.stem for p in package.glob("*.py")] + [p.name for p in package.iterdir() if (p / "__init__.py").is_file()]
    missing = []
    for name in sorted(set(names)):
        if name.startswith("_"):
            continue
        path = package / f"{name}.py" if (package / f"{name}.py").is_file() else package / name / "__init__.py"
        if (ast.get_docstring(ast.parse(path.read_text())) or "").startswith("Deprecated"):
            continue
        if not re.search(rf"`{name}/?`|\b{name}/?[ ,]", doc):
            missing.append(name)
    assert not missing, f"docs/ARCHITECTURE.md does not place these modules: {missing}"


def _architecture_layers():
    """The diagram of docs/ARCHITECTURE.md as {module: layer index} (0 = ground floor)."""
    doc = (ROOT / "docs" / "ARCHITECTURE.md").read_text()
    block = doc.split("## The layers")[1].split("```")[1]
    layers, current = [], []
    for line in block.strip().splitlines():
        left = re.split(r"\s{2,}", line.strip())[0]  # the module column; the job is to its right
        if left == "│":  # the arrow between two layers
            layers.append(current)
            current = []
            continue
        current += [n.strip() for n in left.split(",") if n.strip()]
    layers.append(current)
    return {n.rstrip("/").replace("/", "."): i for i, names in enumerate(layers) for n in names}


def test_architecture_layers_match_the_module_level_imports():
    # "at module level a module imports only from layers above it (or its own)": checked on
    # the code, so the diagram cannot drift from it
    import ast

    layer = _architecture_layers()
    package = ROOT / "oddbands"

    def placed(dotted):
        # a module, else its subpackage (dynamics.stepper -> dynamics), else None (a shim)
        while dotted and dotted not in layer:
            dotted = dotted.rpartition(".")[0]
        return dotted or None

    wrong = []
    for path in sorted(package.rglob("*.py")):
        parts = list(path.relative_to(package).with_suffix("").parts)
        is_init = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if is_init else parts)
        home = placed(name)
        if home is None:
            continue
        pkg = parts[:-1]
        for node in ast.parse(path.read_text()).body:
            if not isinstance(node, ast.ImportFrom) or not node.level:
                continue
            base = pkg[:len(pkg) - (node.level - 1)]
            targets = [".".join(base + [node.module])] if node.module else [".".join(base + [a.name]) for a in node.names]
            for t in targets:
                there = placed(t)
                if there is not None and layer[there] > layer[home]:
                    wrong.append(f"{name} imports {t} (layer {layer[there]} below {layer[home]})")
    assert not wrong, wrong
    assert {"conventions", "lattice", "spectra", "strips", "exceptional", "evaluator.bloch", "cli"} <= set(layer)

"""The command line, run in-process."""
import json

import numpy as np
import pytest

import oddbands as ob
from oddbands import cli, io


def test_bands_netcdf_output_equals_the_api(tmp_path):
    out = tmp_path / "b.nc"
    assert cli.main(["bands", "triangular", "--path", "GMKG", "--n", "40", "--set", "ko=0.5", "--out", str(out)]) == 0
    ref = ob.bands(ob.triangular(), "GMKG", 40, k=1.0, ko=0.5)
    np.testing.assert_array_equal(io.load(out).eigenvalue.values, ref.eigenvalue.values)


def test_bands_json_and_text(capsys):
    cli.main(["bands", "honeycomb", "--n", "10", "--set", "ko2=0.1", "--json"])
    doc = json.loads(capsys.readouterr().out)
    assert json.loads(doc["attrs"]["parameters"]) == {"k1": 1.0, "ko1": 0.0, "k2": 1.0, "ko2": 0.1}
    cli.main(["bands", "square", "--path", "GXMG", "--n", "10"])
    text = capsys.readouterr().out
    n = ob.bands(ob.square(), "GXMG", 10, k=1.0, ko=0.0).sizes["q"]
    assert text.startswith("# square GXMG") and len(text.strip().splitlines()) == 2 + n


@pytest.mark.parametrize("argv, message", [
    (["bands", "hexagonal"], "unknown lattice"),
    (["bands", "triangular", "--set", "k2=1"], "no parameter"),
    (["bands", "triangular", "--set", "ko"], "name=value"),
    (["bands", "triangular", "--set", "ko=__import__('os')"], "not a number"),
    (["bands", "triangular", "--set", "ko=nan"], "finite"),
    (["bands", "triangular", "--path", "GXG"], "unknown path label"),
])
def test_bad_arguments_exit_with_a_message(argv, message):
    with pytest.raises(SystemExit, match=message):
        cli.main(argv)


def test_reproduce_writes_every_file_it_lists(tmp_path, capsys):
    assert cli.main(["reproduce", "--fast", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    files = [p.strip() for line in printed.splitlines() for p in line.split("->")[1].split(",")]
    assert files and all((tmp_path / f.split("/")[-1]).stat().st_size > 0 for f in files)

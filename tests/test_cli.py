"""The command line, run in-process."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import oddbands as ob
from oddbands import cli, storage


def test_bands_netcdf_output_equals_the_api(tmp_path):
    out = tmp_path / "b.nc"
    assert cli.main(["bands", "triangular", "--path", "GMKG", "--n", "40", "--set", "ko=0.5", "--out", str(out)]) == 0
    ref = ob.bands(ob.triangular(), "GMKG", 40, k=1.0, ko=0.5)
    np.testing.assert_array_equal(storage.load(out).eigenvalue.values, ref.eigenvalue.values)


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
    (["bands", "triangular", "--set", "ko=nan"], "'nan' is not a number"),
    (["bands", "triangular", "--set", "ko=inf"], "'inf' is not a number"),
    (["bands", "triangular", "--set", "ko=1_0"], "ko: '1_0' is not a number"),  # float() reads 10
    (["bands", "triangular", "--set", "ko="], "ko: '' is not a number"),
    (["bands", "triangular", "--set", "ko= 1"], "ko: ' 1' is not a number"),
    (["bands", "triangular", "--set", "ko=0x1p3"], "not a number"),
    (["bands", "triangular", "--set", "ko=1e999"], "ko: '1e999' is not finite"),
    (["bands", "triangular", "--set", "ko=1e-400"], r"ko: '1e-400' underflows as a float64 \(to 0\.0;"),
    (["bands", "triangular", "--set", "ko=-2.5e-310"], r"ko: '-2\.5e-310' underflows as a float64 \(to -2\.5e-310;"),
    (["strip", "honeycomb", "--set", "ko1=0.00001e-305"], "ko1: '0.00001e-305' underflows"),
    (["bands", "triangular", "--set", "=1"], "'' is not a parameter name"),
    (["bands", "triangular", "--set", "ko=0.5", "--set", "ko=0.7"], "--set ko is given twice"),
    (["strip", "honeycomb", "--set", "ko1=1", "--set", "ko1=1"], "--set ko1 is given twice"),
    (["strip", "honeycomb", "--set", "ko1=1_0"], "ko1: '1_0' is not a number"),
    (["bands", "triangular", "--path", "GXG"], "unknown path label"),
])
def test_bad_arguments_exit_with_a_message(argv, message):
    with pytest.raises(SystemExit, match=message):
        cli.main(argv)


def test_accepted_numbers_are_the_decimal_floats():
    assert cli._parse_sets(["k=1", "ko=-.5", "k1=+2.", "k2=1e-3", "ko2=-0.0"]) == {
        "k": 1.0, "ko": -0.5, "k1": 2.0, "k2": 1e-3, "ko2": 0.0}
    assert np.signbit(cli._parse_sets(["ko=-0.0"])["ko"])
    # a zero written with any exponent is zero, not an underflow; the smallest normal passes
    assert cli._parse_sets(["k=0e-400", "ko=-0.000e-999", "k1=2.2250738585072014e-308"]) == {
        "k": 0.0, "ko": 0.0, "k1": np.finfo(float).tiny}


@pytest.mark.parametrize("command", ["bands", "strip"])
def test_unwritable_output_is_one_line_naming_the_path_before_any_work(command, tmp_path, capsys, monkeypatch):
    import subprocess
    import sys

    # a folder that cannot exist, whatever else runs on the machine: a fixed path such as
    # /nonexistent is shared by every process (xdist workers, a user's `oddbands check --report
    # /nonexistent/r.md`), and once any of them created it this test saw its own bug report
    out = tmp_path / "missing" / "x.nc"
    line = f"oddbands: cannot write {out}: directory {out.parent} does not exist"
    # before computing: the spectrum is never reached
    monkeypatch.setattr(cli, "bands", lambda *a, **k: pytest.fail("computed before checking --out"))
    with pytest.raises(SystemExit) as info:
        cli.main([command, "triangular", "--n", "5", "--out", str(out)])
    assert info.value.code == line
    # as a user sees it: one line on stderr, exit status 1, no traceback
    res = subprocess.run([sys.executable, "-m", "oddbands.cli", command, "triangular", "--n", "5",
                          "--out", str(out)], capture_output=True, text=True,
                         cwd=Path(__file__).resolve().parents[1])
    assert res.returncode == 1 and res.stdout == ""
    assert res.stderr.strip().splitlines() == [line]
    assert sorted(tmp_path.iterdir()) == []  # and no folder was created for it


def _no_work(monkeypatch):
    """Make computing anything fail the test (the spectrum, the claims)."""
    from oddbands import checks

    monkeypatch.setattr(cli, "bands", lambda *a, **k: pytest.fail("computed before checking the output"))
    monkeypatch.setattr(checks, "check", lambda *a, **k: pytest.fail("checked before checking --report"))


@pytest.mark.parametrize("argv", [
    ["bands", "triangular", "--n", "5", "--out", "{file}/x.nc"],
    ["strip", "honeycomb", "--n", "5", "--out", "{file}/x.nc"],
    ["bands", "triangular", "--n", "5", "--out", "{file}/deeper/x.nc"],
    ["check", "--only", "ep_line", "--report", "{file}/r.md"],
])
def test_output_below_a_file_says_the_file_is_not_a_directory(argv, tmp_path, monkeypatch):
    # /etc/passwd/x.nc: "directory /etc/passwd does not exist" would be false, it exists (as a file)
    f = tmp_path / "a_file"
    f.write_text("")
    _no_work(monkeypatch)
    argv = [a.format(file=f) for a in argv]
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    assert info.value.code == f"oddbands: cannot write {argv[-1]}: {f} is not a directory"


@pytest.mark.parametrize("argv, option", [
    (["bands", "triangular", "--n", "5", "--out", ""], "--out"),
    (["strip", "honeycomb", "--n", "5", "--out", ""], "--out"),
    (["bands", "triangular", "--n", "5", "--out", "  "], "--out"),
    (["check", "--only", "ep_line", "--report", ""], "--report"),
    (["reproduce", "--only", "fig1", "--out", ""], "--out"),
])
def test_an_empty_output_name_is_an_error_not_ignored(argv, option, monkeypatch, capsys):
    # `--out ""` used to print the table as if no --out had been given
    _no_work(monkeypatch)
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    assert info.value.code == f"oddbands: {option} {argv[-1]!r} is empty: give a {'folder' if argv[0] == 'reproduce' else 'file name'}"
    assert capsys.readouterr().out == ""


def test_check_report_in_a_missing_folder_is_refused_like_bands_out(tmp_path, monkeypatch):
    # `check --report` used to create the missing folders that `bands --out` refuses
    _no_work(monkeypatch)
    report = tmp_path / "missing" / "r.md"
    with pytest.raises(SystemExit) as info:
        cli.main(["check", "--only", "ep_line", "--report", str(report)])
    assert info.value.code == f"oddbands: cannot write {report}: directory {report.parent} does not exist"
    assert sorted(tmp_path.iterdir()) == []


def test_check_writes_its_default_report_creating_figures(tmp_path, monkeypatch, capsys):
    # the default location, named by no one, is created (as `reproduce` creates figures/)
    monkeypatch.chdir(tmp_path)
    assert cli.main(["check", "--only", "ep_line"]) == 0
    assert (tmp_path / cli.DEFAULT_REPORT).read_text().startswith("#")


def test_output_that_is_a_directory_is_refused(tmp_path):
    with pytest.raises(SystemExit, match=f"cannot write {tmp_path}: it is a directory"):
        cli.main(["bands", "triangular", "--n", "5", "--out", str(tmp_path)])


def assert_complete(path):
    """Fail unless ``path`` is a whole, readable file of its type (not merely non-empty)."""
    data = path.read_bytes()
    if path.suffix == ".nc":
        storage.load(path)  # format tag + checksum of every variable: a short file is refused
    elif path.suffix == ".png":
        assert data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82"), path
    elif path.suffix == ".gif":
        from PIL import Image

        assert data.startswith(b"GIF89a") and data.endswith(b"\x3b"), path  # the GIF trailer
        with Image.open(path) as im:
            assert im.n_frames == 8, path  # fig3_animation: one period in 8 frames (fast)
    elif path.suffix == ".json":
        assert json.loads(data)
    elif path.suffix == ".md":
        assert data.decode().rstrip().endswith("claims agree."), path
    else:
        raise AssertionError(f"unexpected output {path}")


@pytest.mark.slow  # long (figures / winding at every eigenvalue): run with -m slow (benchmarks/README.md)
def test_reproduce_writes_every_file_it_lists(tmp_path, capsys):
    from oddbands.figures import FIGURES

    assert cli.main(["reproduce", "--fast", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    lines = printed.splitlines()
    assert [line.split(":")[0] for line in lines] == list(FIGURES)
    files = [Path(p.strip()) for line in lines for p in line.split("->")[1].split(",")]
    assert files and all(f.parent == tmp_path for f in files)
    for f in files:
        assert_complete(f)
    # nothing but the listed files: no temporary or staging leftovers
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f.name for f in files)


BANDS_HONEYCOMB = r"""
import sys
from oddbands import cli
sys.argv = ["oddbands", "bands", "honeycomb"]
cli.main()
print(" ".join(m for m in ("sympy", "numba") if m in sys.modules))
"""


def test_bands_honeycomb_with_a_warm_cache_needs_no_sympy_nor_numba_and_prints_the_cold_numbers(tmp_path):
    """Γ is on the path: its flagged points are redone by the near-Γ routes. A cold cache derives
    D, D_site and the real form with sympy and stores what the warm routes need (the kernels'
    constants, oddbands._matrixcode's code of each matrix); a warm process reads them back: no
    sympy, no numba (its few points run the kernels' Python twins), and the same text, digit for
    digit, as the process that derived them."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "ODDBANDS_CACHE_DIR": str(tmp_path)}
    root = Path(__file__).resolve().parents[1]

    def run():
        return subprocess.run([sys.executable, "-c", BANDS_HONEYCOMB], capture_output=True, text=True, check=True,
                              env=env, cwd=root).stdout.splitlines()

    cold = run()
    assert "sympy" in cold[-1].split()  # the cold process really derived them
    warm = run()
    assert warm[-1].split() == [] and warm[:-1] == cold[:-1] and len(cold) > 200


def test_reproduce_reruns_itself_with_single_threaded_blas_only_when_it_forks_and_none_is_set(monkeypatch):
    # forked workers with multi-threaded BLAS oversubscribe the cores; the caller's choice is kept
    assert cli.blas_environment(1, {}) is None
    assert cli.blas_environment(2, {"OMP_NUM_THREADS": "4"}) is None
    env = cli.blas_environment(2, {"PATH": "/bin"})
    assert env == {"PATH": "/bin", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    calls = []
    monkeypatch.setattr(cli.os, "execve", lambda exe, argv, env: calls.append((exe, argv, env)) or (_ for _ in ()).throw(SystemExit(0)))
    for v in cli.BLAS_THREAD_VARS:
        monkeypatch.delenv(v, raising=False)
    monkeypatch.setattr(cli.sys, "argv", ["oddbands", "reproduce", "--jobs", "2", "--out", "x"])
    with pytest.raises(SystemExit):
        cli.main()
    (exe, argv, env), = calls
    assert exe == cli.sys.executable and argv[1] == "-c" and argv[3:] == ["reproduce", "--jobs", "2", "--out", "x"]
    assert env["OPENBLAS_NUM_THREADS"] == "1"
    # the re-run itself (variables now set) and in-process calls (argv given) run as they are
    calls.clear()
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "1")
    monkeypatch.setattr(cli, "cmd_reproduce", lambda args: 0)
    assert cli.main() == 0 and not calls


def test_console_entry_reruns_reproduce_before_importing_the_cli(tmp_path):
    # the console script's parent process only replaces itself: it must not pay for xarray,
    # pandas and the library first (the re-run imports them again)
    code = (
        "import os, sys\n"
        "sys.argv = ['oddbands', 'reproduce', '--jobs=2', '--out', 'x']\n"
        "def execve(exe, argv, env):\n"
        "    heavy = sorted(m for m in ('oddbands.cli', 'xarray', 'pandas', 'oddbands.spectra') if m in sys.modules)\n"
        "    print(repr((argv[3:], env['OPENBLAS_NUM_THREADS'], heavy)))\n"
        "    sys.exit(0)\n"
        "os.execve = execve\n"
        "from oddbands._launch import main\n"
        "main()\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in cli.BLAS_THREAD_VARS}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, cwd=tmp_path)
    assert out.stdout.strip() == repr((["reproduce", "--jobs=2", "--out", "x"], "1", []))
    # one worker: no fork, so no re-run; the full parser runs (here: its --help)
    code1 = code.replace("'--jobs=2'", "'--jobs', '1'").replace("'--out', 'x'", "'--help'")
    out = subprocess.run([sys.executable, "-c", code1], env=env, capture_output=True, text=True, check=True, cwd=tmp_path)
    assert "--jobs" in out.stdout and "usage: oddbands reproduce" in out.stdout

"""The notebooks run end to end and reproduce physics that this file computes on its own.

Each notebook is executed with nbclient in a fresh ``python3`` kernel (working directory a
``tmp_path``). Its last cell asserts a physics check and prints one ``RESULT {json}`` line;
the tests here compare that line with values derived independently of oddbands: a
dynamical matrix built directly from SI Eq. trydyn, :math:`D = (k\\delta + k^o\\epsilon)A(\\mathbf q)`
with :math:`A = \\sum_{\\mathbf d}4\\sin^2(\\mathbf q\\cdot\\mathbf d/2)\\,\\hat{\\mathbf d}\\hat{\\mathbf d}^T`,
a one-line virial stress for the triangular moduli, and the paper's closed forms.

nbclient, nbformat and ipykernel are declared test dependencies: if one is missing this
module fails to import (an error, never a skip).
"""
import json
import math
import os
import pathlib

import numpy as np
import pytest
from scipy import optimize

try:
    import nbclient
    import nbformat
except ImportError as exc:  # declared in the `test` extra: fail loudly, do not skip
    raise ImportError(
        "tests/test_notebooks.py needs nbclient, nbformat and ipykernel "
        "(pip install '.[test]')"
    ) from exc

import oddbands

ROOT = pathlib.Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"
NAMES = ("quickstart", "derivations", "dynamics")
CELL_TIMEOUT = 120  # seconds per cell

# -- an independent triangular lattice (lattice spacing 1) ------------------------------
EPS = np.array([[0.0, 1.0], [-1.0, 0.0]])  # ε_xy = +1
A1 = np.array([1.0, 0.0])
A2 = np.array([0.5, math.sqrt(3) / 2])
BONDS = (A1, A2, A2 - A1)
B1, B2 = 2 * np.pi * np.linalg.inv(np.array([A1, A2])).T  # a_i · b_j = 2π δ_ij
G = np.zeros(2)
M = np.array([np.pi, np.pi / math.sqrt(3)])
K = np.array([4 * np.pi / 3, 0.0])


def tri_D(q, k, ko):
    """D(q) (..., 2, 2) of the triangular lattice from SI Eq. trydyn."""
    q = np.asarray(q, float)
    A = 0
    for d in BONDS:
        s = 4 * np.sin(0.5 * (q @ d)) ** 2
        A = A + s[..., None, None] * np.outer(d, d) / (d @ d)
    return (k * np.eye(2) + ko * EPS) @ A


def tri_disc(q, k, ko):
    """Discriminant (λ1 - λ2)² of D(q): negative where the pair is complex (waves)."""
    D = tri_D(q, k, ko)
    return (D[..., 0, 0] - D[..., 1, 1]) ** 2 + 4 * D[..., 0, 1] * D[..., 1, 0]


def tri_moduli(k, ko):
    """B, μ, A, K^o from the virial stress of affinely strained bonds (one site: no relaxation).

    σ_ij = (1/V) Σ_d d_i (K_d Δu)_j with Δu_n = d_m u_mn and K_d = (kδ + k^oε) d̂ d̂ᵀ; the moduli
    are the τ-basis projections M^{αβ} = ¼ τ^α_ij K_ijmn τ^β_mn.
    """
    V = abs(np.linalg.det(np.array([A1, A2])))
    Kt = sum(np.einsum("i,m,jn->ijmn", d, d, (k * np.eye(2) + ko * EPS) @ np.outer(d, d) / (d @ d))
             for d in BONDS) / V
    tau = np.array([[[1, 0], [0, 1]], [[0, -1], [1, 0]], [[1, 0], [0, -1]], [[0, 1], [1, 0]]])
    Mt = 0.25 * np.einsum("aij,ijmn,bmn->ab", tau, Kt, tau)
    return {"B": Mt[0, 0], "mu": (Mt[2, 2] + Mt[3, 3]) / 2, "A": Mt[1, 0], "Ko": (Mt[2, 3] - Mt[3, 2]) / 2}


# -- running a notebook -----------------------------------------------------------------
def execute(name, tmp_path, monkeypatch):
    """Execute ``notebooks/<name>.ipynb``; return it and the parsed RESULT line."""
    # Platform-standard Jupyter paths (silences jupyter_core's migration warning) and
    # the oddbands this test process imported, not some other installed copy.
    monkeypatch.setenv("JUPYTER_PLATFORM_DIRS", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    package_root = str(pathlib.Path(oddbands.__file__).resolve().parents[1])
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [package_root, os.environ.get("PYTHONPATH")])))
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    client = nbclient.NotebookClient(nb, kernel_name="python3", timeout=CELL_TIMEOUT,
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    last = [c for c in nb.cells if c.cell_type == "code"][-1]
    lines = [line for out in last.get("outputs", []) if out.get("output_type") == "stream"
             for line in out["text"].splitlines() if line.startswith("RESULT ")]
    assert len(lines) == 1, f"{name}: the last cell must print exactly one RESULT line, got {lines}"
    result = json.loads(lines[0][len("RESULT "):])
    assert result["notebook"] == name
    return nb, result


def figures(nb):
    return sum("image/png" in out.get("data", {}) for c in nb.cells if c.cell_type == "code"
               for out in c.get("outputs", []))


# -- committed form ---------------------------------------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_notebook_is_committed_valid_and_without_outputs(name):
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)
    assert 'matplotlib.use("Agg")' in code[0].source
    assert nb.metadata["kernelspec"]["name"] == "python3"


# -- quickstart -------------------------------------------------------------------------
def test_quickstart(tmp_path, monkeypatch):
    nb, r = execute("quickstart", tmp_path, monkeypatch)
    k, ko = r["k"], r["ko"]
    assert figures(nb) >= 2

    # M point: tr D = 8k, det D = 12(k² + k^o²), so λ = 3, 5 at k = 1, k^o = 1/2
    D_M = tri_D(M, k, ko)
    assert np.isclose(np.trace(D_M), 8 * k) and np.isclose(np.linalg.det(D_M), 12 * (k**2 + ko**2))
    lam_M = np.sort(np.roots([1, -np.trace(D_M), np.linalg.det(D_M)]).real)
    np.testing.assert_allclose([z[0] for z in r["lambda_M"]], lam_M, atol=1e-12)
    np.testing.assert_allclose(lam_M, [3, 5], atol=1e-12)
    assert max(abs(z[1]) for z in r["lambda_M"]) == 0

    # threshold r_c: the continuum 1/√3 at small q (Δ ∝ k² − 3k^o²), 1/√3 at M, 0 at K;
    # and at |q| = 1e-3 the smallest r with a negative discriminant of our own D
    angles = np.linspace(0, np.pi / 3, len(r["rc_small_q"]))
    for theta, rc in zip(angles, r["rc_small_q"]):
        q = 1e-3 * np.array([math.cos(theta), math.sin(theta)])
        own = optimize.brentq(lambda x: tri_disc(q, k, x * k), 0.3, 0.9, xtol=1e-14)
        assert abs(rc - own) < 1e-7 and abs(rc - 1 / math.sqrt(3)) < 1e-5
    assert abs(r["rc_M"] - 1 / math.sqrt(3)) < 1e-9 and r["rc_K"] == 0.0

    # EPs along Γ–M–K–Γ at k^o/k = 0.5: zeros of our discriminant on M–K and on K–Γ
    s_M = np.linalg.norm(M - G)
    s_K = s_M + np.linalg.norm(K - M)
    s_end = s_K + np.linalg.norm(G - K)
    np.testing.assert_allclose(r["ticks"], [0, s_M, s_K, s_end], rtol=1e-12)

    def point(s):
        if s <= s_K:
            return M + (s - s_M) / (s_K - s_M) * (K - M)
        return K + (s - s_K) / (s_end - s_K) * (G - K)

    own_eps = [optimize.brentq(lambda s: tri_disc(point(s), k, ko), a, b, xtol=1e-13)
               for a, b in ((s_M, s_K - 1e-9), (s_K + 1e-9, s_end - 1e-3))]
    np.testing.assert_allclose(sorted(r["ep_s"]), own_eps, atol=1e-8)

    # EP in k^o at fixed q
    q = np.array(r["ep_ko_q"])
    own_ko = optimize.brentq(lambda x: tri_disc(q, k, x), 1e-6, 2.0, xtol=1e-14)
    assert abs(r["ep_ko"] - own_ko) < 1e-9

    # wave fraction: a plain 1000 x 1000 midpoint count of our discriminant's sign
    f = (np.arange(1000) + 0.5) / 1000
    qs = f[:, None, None] * B1 + f[None, :, None] * B2
    own_frac = float((tri_disc(qs, k, ko) < 0).mean())
    assert r["wave_fraction_error"] < 1e-4
    assert abs(r["wave_fraction"] - own_frac) < 3e-4, (r["wave_fraction"], own_frac)


# -- derivations ------------------------------------------------------------------------
def test_derivations(tmp_path, monkeypatch):
    nb, r = execute("derivations", tmp_path, monkeypatch)
    assert figures(nb) >= 2

    # triangular moduli: B = 2μ = √3k/2, A = 2K^o = √3k^o/2, and our own virial stress
    k, ko = r["triangular_k"], r["triangular_ko"]
    printed = {"B": math.sqrt(3) / 2 * k, "mu": math.sqrt(3) / 4 * k, "A": math.sqrt(3) / 2 * ko,
               "Ko": math.sqrt(3) / 4 * ko}
    own = tri_moduli(k, ko)
    for name in printed:
        assert abs(r["triangular"][name] - printed[name]) < 1e-12
        assert abs(r["triangular"][name] - own[name]) < 1e-12

    # honeycomb: A = 0 iff k1^o = -6 k2^o, then K^o = √3 k2^o/2 (SI Eqs. HexB-HexK, Fig. S1)
    assert r["hc_ko1_over_ko2_at_A0"] == -6.0
    assert abs(r["hc_Ko_at_A0_over_ko2"] - math.sqrt(3) / 2) < 1e-12

    # Poisson, odd ratio and Young modulus: Methods Eqs. Pois, Oddrat, young with HexB-HexK
    p = r["fig2_params"]
    assert abs(p["ko1"] + 6 * p["ko2"]) < 1e-12
    B = (p["k1"] + 6 * p["k2"]) / (2 * math.sqrt(3))
    mu = math.sqrt(3) * p["k2"] / 2
    Ko = math.sqrt(3) * p["ko2"] / 2
    den = Ko**2 + mu**2 + B * mu
    assert abs(r["fig2_moduli"]["A"]) < 1e-12
    assert abs(r["nu"] - (B * mu - Ko**2 - mu**2) / den) < 1e-10
    assert abs(r["nu_odd"] - Ko * B / den) < 1e-10
    assert abs(r["E"] - 4 * B * (Ko**2 + mu**2) / den) < 1e-10

    # work on the material: dilate, rotate, compress, rotate back encloses -2εθ in (u^0, u^1);
    # a ccw square shear cycle of side s encloses s² in (u^2, u^3): w = A·area01 - 2K^o·area23
    c = r["work_rotation_cycle"]
    assert abs(c["w"] - (-2 * printed["A"] * c["eps_v"] * c["theta"])) < 1e-15
    c = r["work_shear_cycle"]
    assert abs(c["w"] - (-2 * printed["Ko"] * c["s"] ** 2)) < 1e-15

    # claims derived to agree with the paper
    for claim in ("tri_moduli", "hc_moduli", "hc_A_zero", "continuum_spectrum", "ep_line"):
        assert r["verdicts"][claim] == "agrees", claim


# -- dynamics ---------------------------------------------------------------------------
def test_dynamics(tmp_path, monkeypatch):
    nb, r = execute("dynamics", tmp_path, monkeypatch)
    assert figures(nb) >= 1
    k, ko, dt = r["k"], r["ko"], r["dt"]

    # q = m1 b1/N1 + m2 b2/N2 on the periodic N1 x N2 sample
    (n1, n2), (m1, m2) = r["cells"], r["q_index"]
    q = m1 * B1 / n1 + m2 * B2 / n2
    np.testing.assert_allclose(r["q"], q, rtol=1e-12, atol=1e-12)

    # our own eigenvalue of that band (ascending Re λ, ties by Im λ), ω = -iλ (γ = 1)
    lam = sorted(np.linalg.eigvals(tri_D(q, k, ko)), key=lambda z: (round(z.real, 9), z.imag))[r["band"]]
    assert lam.imag != 0  # a propagating wave
    omega = -1j * lam
    measured = complex(*r["measured"])
    assert abs(measured - omega) < 2e-3 * abs(omega)
    # ... and exactly what RK2 does to it: ω_h = i ln(1 - z + z²/2)/dt, z = λ dt
    z = lam * dt
    assert abs(measured - 1j * np.log(1 - z + z**2 / 2) / dt) < 1e-9 * abs(omega)

    # second order in dt; nonlinear shift O(amplitude²)
    assert abs(r["dt_order"] - 2) < 0.1
    assert abs(r["amp_order"] - 2) < 0.1

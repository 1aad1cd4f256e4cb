r"""``run(..., rtol=...)`` on periodic samples: ETDRK4 with the linear part exact, Bloch block by Bloch block.

The overdamped system :math:`\dot y = g(y)` is split as :math:`g(y) = Ly + N(y)` with
:math:`L = -D/\gamma` the package's own linearised force matrix at the reference
configuration (:func:`oddbands.forces.stiffness_matrix`) and :math:`N = g - L` the rest (the
nonlinear remainder and the external force). Cox & Matthews' ETDRK4 (J. Comput. Phys. 176,
430 (2002)) takes :math:`L` exactly and needs four evaluations of g per step:

.. math::

    a &= e^{hL/2}u + \tfrac h2\varphi_1(\tfrac h2L)N(u), \quad
    b = e^{hL/2}u + \tfrac h2\varphi_1(\tfrac h2L)N(a), \\
    c &= e^{hL/2}a + \tfrac h2\varphi_1(\tfrac h2L)(2N(b) - N(u)), \\
    u_{n+1} &= e^{hL}u + h\big[(\varphi_1 - 3\varphi_2 + 4\varphi_3)N(u)
      + (2\varphi_2 - 4\varphi_3)(N(a) + N(b)) + (4\varphi_3 - \varphi_2)N(c)\big],

:math:`\varphi_k = \varphi_k(hL)`, :math:`\varphi_0(z) = e^z`,
:math:`\varphi_{k+1}(z) = (\varphi_k(z) - 1/k!)/z`. With :math:`N \equiv 0` it is the exact
propagator; it is 4th order in h (the stiff-order conditions hold only weakly; measured
4.24 and 3.99 on a 6 x 6 torus wave, h = 0.5, 0.25, 0.125).

Why it is fast where an explicit pair is not: an explicit scheme needs about one evaluation
per unit of :math:`|\lambda|_{max}t` (Movie 2: ~740 for DOP853 at any tolerance); here the
step is limited only by how fast :math:`N(u(t))` varies (Movie 2: 45 steps and the pilot,
192 evaluations, for the Methods RK2's final error). Each evaluation costs more, though: the
right-hand side plus a forward and an inverse FFT of the field and the block products,
~32 µs against ~16 µs per evaluation of the compiled DOP853 on the 30 x 30 torus, and the run
pays fixed costs (φ sets, the pilot); measured, Movie 2 takes about the time of the compiled
DOP853 (``benchmarks/stepper_report.md``).

The blocks. On a fully periodic sample with the particles cell-major on its
:math:`N_1\times N_2` grid, :math:`L` commutes with translations, so a 2D real FFT over the
cell grid (scipy's pocketfft r2c / c2r, called directly; the half plane :math:`N_2\times(N_1/2 + 1)`) makes it block
diagonal with m x m blocks, m = the degrees of freedom per cell. The blocks are the FFTs of
L's columns at cell 0 (no Bloch convention restated), built from the springs touching
cell 0 (the full matrix is not needed); the route takes only samples whose particles are
cell-major on the primitive grid (checked from ``cell_index`` and ``basis``; the tests
check :math:`\mathcal F^{-1}\hat L\mathcal F x = Lx` against the full sparse L), and
anything else (open or clamped samples, inertia, a rectangular cell)
takes the compiled DOP853 (``run``'s attr ``route_choice`` says why).

The φ-functions of each block are exact to round-off and never divide by an eigenvalue
(the Γ block has zero eigenvalues; exceptional points are fine): Taylor series of
:math:`\varphi_0..\varphi_3` of :math:`B = \tfrac h2\hat L/2^s` with :math:`\|B\|_1 \le 1/2`
(degree 16: truncation below 1e-19 relative), then the doubling relation
:math:`\varphi_k(2z) = 2^{-k}[\varphi_0(z)\varphi_k(z) + \sum_{j=1}^k\varphi_j(z)/(k-j)!]`
s times (this is scaling and squaring of the augmented matrix exponential, done on the
m x m blocks), compiled over the blocks.

The step, from the tolerance. A fixed h for the run, set by a Richardson pilot (step
doubling): from :math:`y_0`, one step of :math:`h_p` and two of :math:`h_p/2`; their RMS
difference d gives the local error constant, :math:`d \approx \tfrac{15}{16}Ch_p^5`, and the
global error at :math:`t_f` is modelled as the local errors added up,
:math:`E(h) = t_fCh^4`. The run takes the largest h with
:math:`E(h) \le` ``SAFETY`` :math:`\times` (``atol`` + ``rtol`` rms(:math:`y_0`)),
rounded down to a whole number of steps per snapshot interval, and reports :math:`E(h)` as
the attr ``error_estimate`` (RMS over components). The pilot is trusted for
:math:`h \le 2h_p`; a larger h re-runs it at the larger step (at most ``PILOT_MAX`` pilots).
Cost: 12 evaluations and one chain of doublings (both φ sets) per pilot (Movie 2: one
pilot, 12 of 192 evaluations). It is an estimate, not a bound: it assumes the local errors
add without growth and that :math:`y_0`'s first step is typical of the run. So ``rtol`` here is
a *target* for the global error from a model, as any integrator's rtol is (the pairs control the
local error per step, not the global one). Measured true error / estimate: 0.21 on Movie 2
(max-norm error), 0.86-1.09 (RMS) on a 6 x 6 torus wave run for 2.3, 2.0-2.15 on a forced 4 x 4
honeycomb, 0.04-0.19 on decaying random states (where the first step sees the transient and
the estimate is conservative). Hence ``SAFETY`` = 1/4: true error / tolerance (RMS,
atol + rtol rms(y_0)) at rtol 1e-6 and 1e-9 is 0.19, 0.26 on the wave and 0.39, 0.53 on the
forced honeycomb (with 1/2: up to 1.07), against 0.36, 0.53 and 0.0024, 0.013 for the
package's DOP853 and 0.60, 0.57 and 0.0031, 0.013 for solve_ivp DOP853 at the same rtol, atol.
On Movie 2 the cost is a quarter decade of rtol: at the Methods RK2's error the loosest rtol
that meets it went from 1.8e-7 to 3.2e-7, 192 evaluations (was 188).

The default. Because of that conservatism and the dearer evaluations, ``run`` takes this
route by default only where the pilot predicts it cheaper than DOP853 (:func:`pilot`:
``4 t_f / h`` evaluations, each ``COST_RATIO`` times dearer, against DOP853's
stability-limited ``DOP853_EVALS_PER_UNIT`` :math:`|\lambda|_{max}t_f`); otherwise DOP853
runs, with the pilot's evaluations counted and the reason in ``route_choice``.
``method="etdrk4"`` always takes it, except on a linearly unstable sample with the nonlinear law
(:func:`oddbands.dynamics.adaptive._growing`: σ = max Re λ(L̂) > 0, σ t_f > 0.01), where the
one-pilot model fails (N ~ e^{2σt}, errors amplified by e^{σ(t_f-t)}; review 6 measured errors
10^2-10^3 x rtol): the default runs DOP853 there and the request is a ValueError.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.fft as sfft

from ..evaluator.realspace import _images_ok, jit, overdamped_kernel
from ..forces import stiffness_matrix
from ._etdkernels import _A, _G, _U, _stage, _stage2, phi_blocks  # noqa: F401 (tests use _stage*)
from ._prepared import phi_set

__all__ = ["BlochOperator", "bloch_operator", "unsuitable", "phi_blocks", "pilot", "Pilot", "etdrk4_integrate",
           "SAFETY", "PILOT_MAX", "COST_RATIO", "DOP853_EVALS_PER_UNIT"]

#: the step is chosen for SAFETY times the tolerance (the error model is an estimate: measured true error up
#: to 2.15 x it on a forced honeycomb, so 1/4 keeps that case at 0.53 of the tolerance; 1/2 gave 1.07)
SAFETY = 0.25
#: Richardson pilots at most (each 12 evaluations)
PILOT_MAX = 3
#: status codes (those of :mod:`oddbands.dynamics.adaptive`)
OK, BLOWUP, IMAGE = 0, 1, 2


class BlochOperator:
    """The transform pair of a periodic sample's state and the blocks of its linear part.

    Attributes
    ----------
    grid : tuple of int
        ``(N2, N1, m)``: the state reshaped to the cell grid (first cell index fastest).
    blocks : numpy.ndarray, complex, shape (K, m, m)
        :math:`\\hat L` at the K = N2 (N1//2 + 1) wavevectors of the real FFT's half plane.
    rho : float
        :math:`\\max_k \\|\\hat L_k\\|_1` (the pilot's first step is 8 / rho; kept here, with the cached
        operator, not recomputed per run).
    """

    def __init__(self, grid, blocks):
        self.grid = grid
        self.half = (grid[0], grid[1] // 2 + 1, grid[2])
        self.blocks = blocks
        self.rho = float(np.abs(blocks).sum(axis=1).max()) if len(blocks) else 0.0

    def fwd(self, x, out=None):
        """(2N,) real -> (K, m) complex (into ``out``, (K, m), if given)."""
        o = None if out is None else out.reshape(self.half)
        return _r2c(x.reshape(self.grid), o).reshape(-1, self.grid[2])

    def bwd(self, X, out=None):
        """(K, m) complex -> (2N,) real (into ``out``, (2N,), if given)."""
        o = None if out is None else out.reshape(self.grid)
        return _c2r(X.reshape(self.half), self.grid[1], o).reshape(-1)


try:  # scipy.fft's own pocketfft without its Python dispatch (~7 of a 14 us transform here)
    from scipy.fft._pocketfft import pypocketfft as _pp

    def _r2c(x, out):
        return _pp.r2c(x, (0, 1), True, 0, out, 1)

    def _c2r(X, n1, out):
        return _pp.c2r(X, (0, 1), n1, False, 2, out, 1)
except (ImportError, AttributeError):  # pragma: no cover - the public calls, same transforms
    def _r2c(x, out):
        return sfft.rfft2(x, axes=(0, 1))

    def _c2r(X, n1, out):
        return sfft.irfft2(X, s=(X.shape[0], n1), axes=(0, 1))


def unsuitable(st):
    """Why the exponential route cannot take the setup ``st`` (a short reason), or None."""
    sample = st.sample
    if st.mass is not None:
        return "inertial dynamics (the route has blocks of the overdamped system only)"
    if not sample.fully_periodic:
        return "the sample is not fully periodic (no Bloch blocks)"
    if len(st.clamped):
        return "clamped particles break translation invariance"
    return None


def _cell_major(sample):
    """Whether particle ``c * n_sites + s`` is site s of grid cell (c mod N1, c // N1) (modulo the box)."""
    n1, n2 = sample.cells
    ns = sample.lattice.n_sites
    if sample.cell != "primitive" or sample.n_particles != n1 * n2 * ns:
        return False
    c = np.arange(n1 * n2)
    idx = np.asarray(sample.cell_index)
    return bool(np.all(np.asarray(sample.basis) == np.tile(np.arange(ns), n1 * n2))
                and np.all(np.mod(idx[::ns, 0], n1) == c % n1) and np.all(np.mod(idx[::ns, 1], n2) == c // n1)
                and all(np.all(np.mod(idx[s::ns] - idx[::ns], (n1, n2)) == 0) for s in range(ns)))


class _Springs:
    """The springs of a sample that touch a set of particles (what :func:`stiffness_matrix` reads)."""

    def __init__(self, sample, keep):
        self.rest, self.tail, self.head = (np.asarray(a)[keep] for a in (sample.rest, sample.tail, sample.head))
        self.dim = sample.dim


def cell_columns(st):
    """L's columns at cell 0's m degrees of freedom, (2N, m) real: from the springs touching cell 0 only.

    A column of :math:`D` at particle p holds only the springs of p, so the stiffness matrix
    of those springs has the same columns there (and costs ~1/N of the full one).
    """
    sample = st.sample
    ns = sample.lattice.n_sites
    keep = (np.asarray(sample.tail) < ns) | (np.asarray(sample.head) < ns)
    D0 = stiffness_matrix(_Springs(sample, keep), st.k[keep], st.ko[keep])
    return -D0[:, :2 * ns].toarray() / st.gamma


def bloch_operator(st):
    """The :class:`BlochOperator` of ``st``, or (None, reason).

    Returns
    -------
    (BlochOperator or None, str or None)
    """
    why = unsuitable(st)
    if why is not None:
        return None, why
    sample = st.sample
    if not _cell_major(sample):
        return None, f"the particles are not cell-major on a {sample.cells} grid of primitive cells"
    n1, n2 = sample.cells
    m = sample.dim // (n1 * n2)
    grid = (n2, n1, m)
    cols = cell_columns(st).T.reshape((m,) + grid)
    blocks = np.ascontiguousarray(np.moveaxis(sfft.rfft2(cols, axes=(1, 2)), 0, -1).reshape(-1, m, m))
    return BlochOperator(grid, blocks), None


class _Stepper:
    """ETDRK4 steps of one setup: transforms into fixed buffers, g through the compiled kernel.

    The step loop is Python (pocketfft is not callable from numba): per step four right-hand
    sides, four forward and four inverse transforms and four calls of :func:`_stage`, no
    allocation but the new state.
    """

    def __init__(self, op, args):
        self.op, self.args = op, args
        self.rhs, self.rhs_args = overdamped_kernel(args)  # g(y) = rhs(*rhs_args, y, out), one dispatch less
        K, m = op.blocks.shape[:2]
        n = int(np.prod(op.grid))
        self.W = np.empty((9, K, m), np.complex128)
        self.half = [w.reshape(op.half) for w in self.W]  # views the transforms write into / read
        self.x, self.gx = np.empty(n), np.empty(n)
        self.x3, self.g3 = self.x.reshape(op.grid), self.gx.reshape(op.grid)
        self.nfev = 0
        self.stage = _stage2 if m == 2 else _stage

    def start(self, y):
        """Load the step's start state y (its transform into W[U])."""
        _r2c(y.reshape(self.op.grid), self.half[_U])

    def step(self, y, P):
        """One step from y (W[U] its transform): the new y (a new array; W[U] its transform)."""
        rhs, args, Lh, W, half, n1, stage = (self.rhs, self.rhs_args, self.op.blocks, self.W, self.half,
                                             self.op.grid[1], self.stage)
        rhs(*args, y, self.gx)
        _r2c(self.g3, half[_G])
        stage(0, W, Lh, P)
        for which in (1, 2, 3):
            _c2r(half[_A + which - 1], n1, self.x3)
            rhs(*args, self.x, self.gx)
            _r2c(self.g3, half[_G])
            stage(which, W, Lh, P)
        self.nfev += 4
        return _c2r(half[_U], n1, None).reshape(-1)

    def advance(self, y, h, n, P=None):
        """n steps of h from y (for the pilot): the final y."""
        P = phi_blocks(self.op.blocks, h) if P is None else P
        self.start(y)
        for _ in range(n):
            y = self.step(y, P)
        return y


def _rms(x):
    return float(np.sqrt(np.mean(x * x)))


def choose_step(stepper, y0, tol, t_final, h_max):
    """Richardson pilot(s): (h, C, pilots) with the global error model E(h) = t_final C h^4.

    The first pilot step is 8 / max_k ||L̂_k||_1 (a few periods of the fastest mode), capped
    at ``h_max``; h is trusted up to twice the pilot's step.
    """
    rho = stepper.op.rho
    h_p = min(h_max, 8.0 / rho) if rho > 0 else h_max
    for pilot in range(1, PILOT_MAX + 1):
        fine_set, coarse_set = phi_set(stepper.op, h_p / 2, sets=2)
        coarse = stepper.advance(y0, h_p, 1, coarse_set)
        fine = stepper.advance(y0, h_p / 2, 2, fine_set)
        C = _rms(coarse - fine) * 16.0 / 15.0 / h_p ** 5
        h = (SAFETY * tol / (t_final * C)) ** 0.25 if C > 0 else math.inf
        if not math.isfinite(C):
            return h_p / 2, C, pilot  # a blow-up inside the pilot: the run itself will report it
        if h <= 2 * h_p or h_p >= h_max or pilot == PILOT_MAX:
            return min(h, 2 * h_p, h_max), C, pilot
        h_p = min(h, 4 * h_p, h_max)
    raise AssertionError("unreachable")


@jit
def _absmax(y, n):
    """max |y[:n]|, or NaN if any is NaN (a plain max would drop it)."""
    m = 0.0
    for i in range(n):
        a = abs(y[i])
        if not a <= m:
            m = a  # a NaN is kept: NaN <= m is False, and nothing replaces it afterwards
    return m


def _image_safe_amplitude(img):
    """Largest max|u| below which no spring can span half the box (the minimum-image check passes).

    A spring's separation d + u_h - u_t has fractional box coordinates f_j with
    |f_j| <= max_s |d_s W_j| + 2 max|u| (|W_0j| + |W_1j|); its minimum image is itself while
    |f_j| < 1/2. Below this amplitude the per-spring check is skipped (it costs ~12 µs per
    step on Movie 2), at or above it runs.
    """
    rest, W = img[3], img[4]
    a = np.abs(rest @ W).max(axis=0)
    b = np.abs(W).sum(axis=0)
    return float(max(0.0, np.min((0.5 - 1e-6 - a) / (2 * b))))


class Pilot:
    """What the pilot found: the step wanted, the error constant, and whether the route pays.

    Attributes
    ----------
    stepper : _Stepper
    h : float
        The step wanted (before rounding to whole steps per snapshot interval).
    C : float
        Local error constant, local error ≈ C h^5.
    pilots, nfev : int
        Pilots run, and their right-hand-side evaluations.
    lam_max : float
        The largest |λ| over the blocks (eigenvalues of L̂).
    worthwhile : bool
        Whether the run is predicted cheaper than DOP853 (see :func:`pilot`); ``why`` says so in words.
    """

    def __init__(self, stepper, h, C, pilots, lam_max, t_final):
        self.stepper, self.h, self.C, self.pilots, self.lam_max = stepper, h, C, pilots, lam_max
        self.nfev = stepper.nfev
        ours = COST_RATIO * 4 * math.ceil(t_final / h * (1 - 1e-12)) if h > 0 else math.inf
        theirs = DOP853_EVALS_PER_UNIT * lam_max * t_final
        self.worthwhile = bool(ours < theirs)
        self.why = (f"the pilot's step h = {h:.3g} needs {ours / COST_RATIO:.0f} evaluations, costing as much as "
                    f"{ours:.0f} of DOP853's; DOP853's stability limit alone takes ~{theirs:.0f} "
                    f"(|λ|max = {lam_max:.3g})")


#: cost of one ETDRK4 evaluation (the RHS, two FFTs of the field, the block products) over one of
#: the compiled DOP853 (the RHS and its stage sums): 32 µs / 16 µs on the 30 x 30 torus (measured),
#: plus ~20 % for the route's fixed costs (φ sets, the pilot) spread over a Movie-2 run
COST_RATIO = 2.4
#: DOP853's evaluations per unit of |λ|max t at its stability limit (Movie 2: 733 for |λ|max t_f = 450)
DOP853_EVALS_PER_UNIT = 1.6


def pilot(op, args, y0, t_out, rtol, atol, lam_max=None):
    """Richardson pilot(s) for an ETDRK4 run of the kernels' tuple ``args``: a :class:`Pilot`.

    The default route takes ETDRK4 only where it is predicted cheaper than DOP853: its
    ``4 t_f / h`` evaluations, each ``COST_RATIO`` times dearer, against DOP853's lower bound
    ``DOP853_EVALS_PER_UNIT |λ|max t_f`` (its stability limit; accuracy can only add).
    """
    stepper = _Stepper(op, args)
    tol = atol + rtol * _rms(y0)
    t_final = float(t_out[-1])
    h, C, pilots = choose_step(stepper, y0, tol, t_final, float(np.diff(t_out).max()))
    lam_max = float(np.abs(np.linalg.eigvals(op.blocks)).max()) if lam_max is None else lam_max
    return Pilot(stepper, h, C, pilots, lam_max, t_final)


def etdrk4_integrate(st, pl, y0, t_out, threshold, check_images, img, records):
    """Run ETDRK4 at the pilot's step to each time of ``t_out`` (t_out[0] = 0), writing ``records[j]``.

    Returns
    -------
    (status, records written, steps, evaluations (pilot included), t reached, error estimate, step sizes)
    """
    stepper, op, h_want, C = pl.stepper, pl.stepper.op, pl.h, pl.C
    safe = _image_safe_amplitude(img) if check_images else 0.0
    intervals = np.diff(t_out)
    phis, n_u = {}, st.sample.dim
    y = np.array(y0, dtype=float)
    stepper.start(y)
    records[0] = y
    t, steps, err = 0.0, 0, 0.0
    for j, span in enumerate(intervals, start=1):
        n = max(1, math.ceil(span / h_want * (1 - 1e-12)))
        h = span / n
        if h not in phis:  # at most two step sizes: the snapshot interval's and the last one's
            phis[h] = phi_set(op, h)
        for _ in range(n):
            y = stepper.step(y, phis[h])
            steps += 1
            t += h
            amax = _absmax(y, n_u)
            if not amax <= threshold:  # also catches NaN
                records[j] = y
                return BLOWUP, j + 1, steps, stepper.nfev, t, err, sorted(phis)
            if check_images and not amax < safe and not _images_ok(img[0], img[1], img[2], img[3], img[4], img[5],
                                                                   y, img[6][0]):
                return IMAGE, j, steps, stepper.nfev, t, err, sorted(phis)
        err += span * C * h ** 4  # E = sum over segments of (length) C h^4
        t = float(t_out[j])
        records[j] = y
    return OK, len(t_out), steps, stepper.nfev, t, err, sorted(phis)

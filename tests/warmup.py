"""Compile the suite's numba kernels once per run, before the xdist workers start (tests/conftest.py).

Run as ``python tests/warmup.py GROUP`` (GROUP one of :data:`GROUPS`), one subprocess per group,
the groups side by side: each calls the public routes the tests call, with the same argument
types, so numba writes each kernel's machine code once into the caches the workers then read
(``oddbands/__pycache__`` beside the package's sources, and ``$ODDBANDS_CACHE_DIR/__pycache__``
beside the generated kernels). Without it, each worker compiles what it meets first, and both
workers meet the same kernels at the same time.

It only fills caches: nothing here is asserted, a failure here fails no test (the test that
calls the same route reports it), and with warm caches each group only loads (a few seconds).
The groups are balanced by their measured cold compile time (55-65 s of CPU each; warm, 3 s).
A call that fails or warns (tests/conftest.py runs the groups under the suite's warning filters,
warnings as errors) ends its group: the kernels after it are compiled by the tests, as without it.

The groups must not compile the same kernel: numba's cache index is a read-modify-write, so two
processes saving signatures of one function at once can mix up their machine code.
"""
import sys

import numpy as np


def _q(rng, n, *, near_gamma=0, read_only=False):
    """n wavevectors in the zone, ``near_gamma`` of them at |q| ~ 1e-3 (the near-Γ redo route)."""
    q = rng.uniform(-4.0, 4.0, (n, 2))
    q[:near_gamma] *= 2.5e-4
    if read_only:  # the zone grids are read-only cached arrays: numba types them apart
        q.setflags(write=False)
    return q


def _params(lattice, rng):
    return {p: float(rng.uniform(-0.4, 0.4) if p.startswith("ko") else rng.uniform(0.5, 1.5))
            for p in lattice.parameters}


def spectra():
    """The small-matrix eigensolver (_francis), the real-form kernels and the near-Γ kernel."""
    import oddbands as ob
    from oddbands import _smalleig, fast

    rng = np.random.default_rng(0)
    A = rng.standard_normal((300, 4, 4))
    _smalleig.eigvals_real_batch(A, parallel=False)
    _smalleig.eig_real_batch_with_bound(A, parallel=False)
    _smalleig.eigvals_real_batch(A, parallel=True)
    for lattice in (ob.honeycomb(), ob.kagome(), ob.honeycomb(nnn=False)):
        p = _params(lattice, rng)
        ob.spectrum(lattice, _q(rng, 600, near_gamma=20), **p)
    lattice = ob.honeycomb()
    ob.spectrum(lattice, _q(rng, fast.PARALLEL_MIN), **_params(lattice, rng))
    # one lattice's 2x2 kernel (self-contained: it calls no cached kernel of the package) here
    # rather than in dynamics(), which was the longer group by about that much (68 s against 60 s)
    _sweeps_2x2(ob.square(diagonals=True), rng)


def _sweeps_2x2(lattice, rng):
    """The serial 2x2 kernel of ``lattice`` for writable and read-only wavevectors."""
    import oddbands as ob
    from oddbands import fast

    p = _params(lattice, rng)
    for read_only in (False, True):
        ob.spectrum(lattice, _q(rng, 2 * fast.NUMPY_MAX, read_only=read_only), **p)


def dynamics():
    """The stepper's kernels (Krylov, DOP853, ETDRK4, ETD-AB5, the bond loop) and the 2x2 sweeps."""
    import oddbands as ob
    from oddbands import dynamics as dyn, fast
    from oddbands import geometry

    rng = np.random.default_rng(0)
    tri = ob.triangular()
    s = geometry.finite_sample(tri, (3, 3))
    u0 = np.zeros((s.n_particles, 2))
    dyn.run(s, u0, t_final=1.0, rtol=1e-6, k=1.0, ko=0.1)  # krylov
    dyn.run(s, u0, dt=0.05, n_steps=4, k=1.0, ko=0.1)  # rk2
    torus = geometry.finite_sample(tri, (6, 6))
    u = 1e-2 * rng.standard_normal((torus.n_particles, 2))
    m2 = dict(k=1.0, ko=0.3)
    dyn.run(torus, u, t_final=1.0, rtol=1e-6, law="nonlinear", method="dop853", **m2)
    dyn.run(torus, u, t_final=1.0, rtol=1e-6, law="nonlinear", **m2)  # the default route
    small = 1e-2 * rng.standard_normal((16, 2))  # a 4 x 4 sample's particles
    for sample, extra in ((geometry.finite_sample(tri, (4, 4), periodic=False), {}),
                          (geometry.finite_sample(tri, (4, 4)), {"mass": 1.0})):  # open; inertial
        dyn.run(sample, small, t_final=1.0, rtol=1e-6, law="nonlinear", **extra, **m2)
    dyn.run(torus, u, t_final=1.0, rtol=1e-4, law="nonlinear", method="etdrk4", **m2)
    dyn.run(torus, u, t_final=4.0, dt=2.0, rtol=1e-7, law="nonlinear", method="etdab5", **m2)
    hc = geometry.finite_sample(ob.honeycomb(), (4, 4))
    dyn.run(hc, 1e-3 + np.zeros((hc.n_particles, 2)), t_final=1.0, rtol=1e-4, law="nonlinear",
            method="etdrk4", k1=1.0, k2=0.0, ko1=0.3, ko2=0.0)
    for lattice in (tri, ob.square()):
        _sweeps_2x2(lattice, rng)
    ob.spectrum(tri, _q(rng, fast.PARALLEL_MIN), **_params(tri, rng))
    # parameters given as lists (a grid over them): the kernel gets read-only broadcast views,
    # which numba types apart from a scalar's array
    for n, k in ((fast.NUMPY_MAX, 1.0), (fast.NUMPY_MAX, [1.0, 1.2]), (fast.PARALLEL_MIN // 4, [1.0, 1.2])):
        ob.spectrum(tri, _q(rng, n), k=k, ko=[0.1, 0.5])


GROUPS = {"spectra": spectra, "dynamics": dynamics}


if __name__ == "__main__":
    for name in sys.argv[1:]:
        GROUPS[name]()

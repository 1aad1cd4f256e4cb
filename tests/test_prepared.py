"""The exponential route's per-setup cache (oddbands.dynamics._prepared): never stale, never different.

References: the same run with every cache emptied first (bitwise), the uncached builders
(bloch_operator, phi_blocks, numpy's eigvals) and runs whose constants, force or sample differ.
"""
import numpy as np
import pytest

import oddbands as ob
from oddbands import dynamics as dyn
from oddbands import sample as smp
from oddbands.dynamics import _prepared as pr
from oddbands.dynamics import exponential as ex
from oddbands.dynamics._common import setup

TRI = ob.triangular()


def _clear():
    pr._prepared.cache_clear()
    pr._phi_set.cache_clear()


def _run(s, u0, **kw):
    P = dict(k=1.0, ko=0.7)
    P.update(kw.pop("P", {}))
    return dyn.run(s, u0, t_final=2.0, dt=0.5, rtol=1e-6, law="nonlinear", method="etdrk4", **P, **kw)


@pytest.fixture()
def torus():
    s = smp.finite_sample(TRI, (6, 6))
    rng = np.random.default_rng(3)
    return s, 0.05 * rng.standard_normal((s.n_particles, 2))


def test_a_cached_run_is_bitwise_the_uncached_one(torus):
    s, u0 = torus
    _clear()
    cold = _run(s, u0)
    hits = pr._prepared.cache_info().hits
    warm = _run(s, u0)
    assert pr._prepared.cache_info().hits == hits + 1  # the second run did use the cache
    assert np.array_equal(cold.u.values, warm.u.values)
    assert cold.attrs["rhs_evaluations"] == warm.attrs["rhs_evaluations"]
    assert cold.attrs["error_estimate"] == warm.attrs["error_estimate"]


@pytest.mark.parametrize("change", ["constants", "force", "gamma", "sample"])
def test_a_changed_setup_is_not_served_stale(torus, change):
    s, u0 = torus
    _run(s, u0)  # fills the cache with the first setup
    kw = {"constants": dict(P=dict(ko=0.5)), "force": dict(force=np.full((s.n_particles, 2), 1e-3)),
          "gamma": dict(gamma=1.3), "sample": {}}[change]
    s2 = smp.finite_sample(TRI, (6, 4)) if change == "sample" else s
    u2 = u0[:s2.n_particles]
    warm = _run(s2, u2, **kw)
    _clear()
    cold = _run(s2, u2, **kw)
    assert np.array_equal(warm.u.values, cold.u.values)
    base = _run(s, u0)
    assert warm.u.values.shape != base.u.values.shape or not np.array_equal(warm.u.values, base.u.values)


def test_the_cached_objects_equal_the_uncached_builders(torus):
    s, _ = torus
    st = setup(s, dict(k=1.0, ko=0.7), law="nonlinear")
    prep = pr.prepared(st)
    op, _ = ex.bloch_operator(st)
    assert np.array_equal(prep.op.blocks, op.blocks)
    assert pr.prepared(setup(s, dict(k=1.0, ko=0.7), law="nonlinear")) is prep  # equal values, one entry
    assert pr.prepared(setup(s, dict(k=1.0, ko=0.71), law="nonlinear")) is not prep
    # the closed-form |λ|max of the 2 x 2 blocks against LAPACK (relative round-off of the roots)
    lam = np.abs(np.linalg.eigvals(op.blocks)).max()
    assert abs(prep.lam_max - lam) <= 1e-13 * lam
    # and max Re λ (the growth rate the exponential routes refuse on): ~0 here (stable), +1.21 on the
    # unstable honeycomb of test_exponential; the general m x m path is LAPACK itself
    assert abs(prep.sigma - np.linalg.eigvals(op.blocks).real.max()) <= 1e-13 * lam
    from oddbands.forces import stiffness_matrix

    s6 = smp.finite_sample(ob.honeycomb(), (6, 6))
    hc = setup(s6, dict(k1=1.0, k2=0.3, ko1=2.5, ko2=-1.0), law="nonlinear")
    dense = np.linalg.eigvals(-stiffness_matrix(s6, hc.k, hc.ko).toarray() / hc.gamma).real.max()  # the full L
    assert dense > 1.0 and abs(pr.prepared(hc).sigma - dense) <= 1e-12 * pr.prepared(hc).lam_max
    h = 0.37
    assert np.array_equal(pr.phi_set(prep.op, h), ex.phi_blocks(op.blocks, h))
    assert pr.phi_set(prep.op, h) is pr.phi_set(prep.op, h)


def test_the_multistep_route_cached_is_bitwise_uncached(torus):
    from oddbands.dynamics import etdab as ea

    s, u0 = torus
    kw = dict(t_final=4.0, dt=2.0, rtol=1e-6, law="nonlinear", method="etdab5", k=0.0, ko=1.0)
    _clear()
    ea._coefficients.cache_clear()
    wave = dyn.plane_wave(s, (0, -1), 1, 0.04, k=0.0, ko=1.0).u.values
    cold = dyn.run(s, wave, **kw)
    warm = dyn.run(s, wave, **kw)
    assert cold.attrs["method"] == "etdab5" and ea._coefficients.cache_info().hits >= 1
    assert np.array_equal(cold.u.values, warm.u.values) and cold.attrs == {**warm.attrs, "seconds": cold.attrs["seconds"]}

"""Batched inner paths of the public functions against their one-point references."""
import numpy as np

import oddbands as ob
from oddbands import exceptional as ex


def test_batched_critical_ratio_equals_the_per_point_root_find():
    """critical_ratio scans and bisects every q at once; each value equals brentq on the
    indicator at that q (_critical_at), on a lattice with a 2x2 and one with a 4x4 D."""
    for lat, fixed, n, rtol in ((ob.triangular(), {"k": 1.0}, 40, 1e-14),
                                (ob.honeycomb(), {"k1": 1.0, "k2": 0.3}, 16, 1e-11)):
        path = ob.bz_path(lat, "GMKG", n)
        got = ex.critical_ratio(lat, path, **fixed).values
        inner = path.values[1:-1]  # Γ at both ends takes its q -> 0 limit instead
        ref = np.array([ex._critical_at(lat, qq, fixed, 1e7) for qq in inner])
        # the 4x4 indicator comes from eigenvalues: its sign change is located to ~1e-13
        np.testing.assert_allclose(got[1:-1], ref, rtol=rtol, atol=0)
        assert np.array_equal(np.isinf(got[1:-1]), np.isinf(ref))

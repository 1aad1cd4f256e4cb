"""What the exponential routes of ``run(..., rtol=...)`` build once per (sample, constants, law): cached by value.

A run on Movie 2's torus spends ~5 ms outside its step loop (measured, session 6): the Bloch
operator (the springs of cell 0 and their FFT, 0.5 ms), the force law's arrays (0.2 ms), the
blocks' eigenvalues (0.8 ms through LAPACK), two φ chains (0.6 ms each). None of it depends on
the initial state or the tolerance, so a second run of the same sample and constants need not
pay it again. The key is the *value* of everything these objects are built from:

* the :class:`~oddbands.geometry.Sample` itself (a frozen dataclass whose arrays are
  read-only, hashed by identity: a different sample object is a different key, never a
  stale hit; the cache holds a reference, so an identity is never reused),
* the law, the validated scalar constants (sorted items), γ, the mass,
* the bytes of the external force and of the clamped indices.

The per-spring constants ``k, ko`` are functions of the sample and the constants, so they need
no key of their own. The cached holders are never mutated by the routes (the step loops
own their work buffers); their arrays stay writeable because numba compiles a separate
specialisation for read-only arrays (a compile per kernel, for nothing).
"""
from __future__ import annotations

import numpy as np

from .._cache import cached
from ._common import Setup

__all__ = ["setup_key", "prepared", "phi_set", "Prepared"]


def setup_key(st: Setup):
    """The value key of ``st`` (see the module docstring): hashable, equal for equal setups."""
    return (st.sample, st.law, tuple(sorted((k, float(v)) for k, v in st.values.items())), st.gamma, st.mass,
            st.fext.tobytes(), np.asarray(st.clamped, np.int64).tobytes())


class _Keyed:
    """A setup carried through the cache under its value key (hash and equality by the key only)."""

    __slots__ = ("st", "key")

    def __init__(self, st):
        self.st, self.key = st, setup_key(st)

    def __hash__(self):
        return hash(self.key)

    def __eq__(self, other):
        return isinstance(other, _Keyed) and self.key == other.key


class Prepared:
    """The route's objects of one setup (treat as read-only).

    Attributes
    ----------
    op : BlochOperator or None
        None when the route cannot take the setup; ``why`` then says why.
    lam_max, sigma : float
        max |λ| and max Re λ over the blocks' eigenvalues (closed form for 2 x 2 blocks): sigma > 0 is
        a linearly unstable sample (its growth rate).
    F, args : the force law and the compiled kernels' tuple (:mod:`oddbands.dynamics.system`).
    check_images, img : the minimum-image check's flag and arrays (:mod:`oddbands.dynamics.adaptive`).
    """

    def __init__(self, st):
        from .adaptive import _image_args
        from .exponential import bloch_operator
        from .system import force_function, kernel_args

        self.op, self.why = bloch_operator(st)
        self.lam_max, self.sigma = (float("nan"),) * 2 if self.op is None else _spectrum(self.op.blocks)
        self.F = force_function(st)
        self.args = kernel_args(st, self.F)
        self.check_images, self.img = _image_args(st, self.F)


def _spectrum(blocks):
    """(max_k |λ|, max_k Re λ) over the eigenvalues of the blocks (K, m, m): for m = 2 the quadratic's
    roots (~30 µs for Movie 2's 480 blocks against 0.8 ms for LAPACK's batched eigvals)."""
    if blocks.shape[1] != 2:
        lam = np.linalg.eigvals(blocks)
    else:
        a, b, c, d = blocks[:, 0, 0], blocks[:, 0, 1], blocks[:, 1, 0], blocks[:, 1, 1]
        half = 0.5 * (a + d)
        disc = np.sqrt(0.25 * (a - d) ** 2 + b * c)  # (tr/2)^2 - det without the cancellation of tr^2 - 4 det
        lam = np.concatenate([half + disc, half - disc])
    return float(np.abs(lam).max()), float(lam.real.max())


@cached(maxsize=16)
def _prepared(keyed):
    return Prepared(keyed.st)


def prepared(st: Setup) -> Prepared:
    """The :class:`Prepared` objects of ``st``, built once per value key (16 setups kept)."""
    return _prepared(_Keyed(st))


class _PhiSet:
    """Holder of a φ array (kept writeable: see the module docstring)."""

    __slots__ = ("P",)

    def __init__(self, P):
        self.P = P


@cached(maxsize=64)
def _phi_set(op, h, sets):
    from .exponential import phi_blocks

    return _PhiSet(phi_blocks(op.blocks, h, sets=sets))


def phi_set(op, h, sets=1):
    """ETDRK4's φ coefficient blocks of ``op`` (a cached :class:`BlochOperator`, hashed by identity) at ``h``.

    Cached per (operator, h, sets), 64 kept: a repeated run at the same step (the run's h is
    ``span / n``, the pilot's ``8 / ρ``: the same floats each time) pays no φ chain.
    """
    return _phi_set(op, float(h), int(sets)).P

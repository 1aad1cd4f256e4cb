r"""Symbolic dynamical matrix D(q) of a lattice of odd springs, derived by sympy.

Nothing here is typed in per lattice. Each bond's linearised stiffness comes from the force
law (``conventions.bond_stiffness``) and is Bloch-summed into the blocks of D(q) with the
phases of ``conventions`` item 3:

.. math::
   D^{\alpha\alpha} \mathrel{+}= K,\quad D^{\beta\beta} \mathrel{+}= K,\quad
   D^{\alpha\beta} \mathrel{+}= -K e^{i\mathbf q\cdot\boldsymbol\varphi},\quad
   D^{\beta\alpha} \mathrel{+}= -K e^{-i\mathbf q\cdot\boldsymbol\varphi}.

A bond whose two ends are the same basis site contributes
:math:`K(2 - 2\cos\mathbf q\cdot\mathbf d)`, which is written :math:`4K\sin^2(\mathbf q
\cdot\mathbf d/2)`: the naive :math:`1-\cos` form loses every digit near Γ, where D and
its eigenvalues are :math:`O(q^2)`.

D(q) is linear in every spring constant: each entry is assembled as
:math:`\sum_p p\,(\text{geometry})`.

sympy is imported by the functions here, and ``qx``, ``qy`` are made on first use (module
``__getattr__``), so importing this module (every numeric module does) costs nothing: a
first ``spectrum`` whose kernel is already on disk need not load sympy (~0.3 s).
"""
from __future__ import annotations

from . import conventions
from ._cache import cached
from .lattice import Lattice
from .validation import gauge_name

__all__ = ["qx", "qy", "wavevector_symbols", "parameter_symbol", "dynamical_matrix", "translation_basis",
           "translation_basis_matrix"]

@cached(maxsize=1)
def wavevector_symbols():
    """``(qx, qy)``: the Cartesian wavevector components (real sympy symbols), also reachable
    as ``oddbands.symbolic.qx`` and ``qy``."""
    import sympy as sp

    return sp.symbols("qx qy", real=True)


def __getattr__(name):
    # PEP 562: qx, qy exist once asked for (then they are plain module globals)
    if name in ("qx", "qy"):
        globals().update(zip(("qx", "qy"), wavevector_symbols()))
        return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def parameter_symbol(name):
    """The real sympy symbol of a spring-constant name."""
    import sympy as sp

    return sp.Symbol(name, real=True)


@cached(maxsize=128)
def dynamical_matrix(lattice: Lattice, gauge: str = conventions.DEFAULT_GAUGE) -> sp.Matrix:
    r"""Exact dynamical matrix :math:`D(\mathbf q)` of ``lattice``.

    Parameters
    ----------
    lattice : Lattice
    gauge : {"cell", "site"}
        Bloch gauge (``conventions`` item 3).

    Returns
    -------
    sympy.ImmutableMatrix, shape (2n, 2n)
        Immutable: the result is cached per (lattice, gauge) and shared by every caller.
        In the symbols ``qx``, ``qy`` and the lattice's parameter names (all real).
        Index ``2 alpha + i``. The force on a Bloch wave is ``F(q) = -D(q) u(q)``.

    Examples
    --------
    >>> import oddbands as ob
    >>> D = ob.dynamical_matrix(ob.square())
    >>> D[0, 1]
    4*ko*sin(qy/2)**2
    """
    import sympy as sp

    gauge_name(gauge)
    qx, qy = wavevector_symbols()

    def factors(bond, a, b, d):
        phi = d if gauge == "site" else lattice.cell_vector(bond.cell)
        arg = conventions.BLOCH_SIGN * (qx * phi[0] + qy * phi[1])
        if a == b:
            # K (2 - e^{iφ} - e^{-iφ}) in the stable sin² form
            return {(a, a): 4 * sp.sin(arg / 2) ** 2}
        return {(a, a): 1, (b, b): 1, (a, b): -sp.exp(sp.I * arg), (b, a): -sp.exp(-sp.I * arg)}

    return _assemble(lattice, factors)


def _assemble(lattice, factors):
    """Sum bonds into a (2n, 2n) matrix: block (r, c) of bond b gets ``factors[(r, c)] K_b``.

    ``factors(bond, tail_index, head_index, d)`` returns the site-block factors of a bond.
    Entries are built as sum_p p * Add(terms) by hand: sympy's ``collect`` rewrites
    exp(-i x/3) as exp(i x)**(-1/3), which is wrong off the principal branch.
    """
    import sympy as sp

    terms = {p: {} for p in lattice.parameters}
    for bond in lattice.bonds:
        a = lattice.site_index(bond.tail)
        b = lattice.site_index(bond.head)
        d = lattice.bond_vector(bond)
        blocks = factors(bond, a, b, d)
        for name, unit in ((bond.k, (1, 0)), (bond.ko, (0, 1))):
            K = conventions.bond_stiffness(d, *unit)  # the part of K proportional to `name`
            for (r, c), f in blocks.items():
                if f == 0:
                    continue
                for i in range(2):
                    for j in range(2):
                        if K[i][j] != 0:
                            terms[name].setdefault((2 * r + i, 2 * c + j), []).append(K[i][j] * f)

    def entry(i, j):
        return sp.Add(*(parameter_symbol(p) * sp.Add(*t[(i, j)]) for p, t in terms.items() if (i, j) in t))

    return sp.Matrix(lattice.dim, lattice.dim, entry)


def translation_basis(n):
    """Exact orthogonal n x n matrix whose first column is the uniform vector 1/√n.

    The other columns are the Helmert contrasts ``(1, ..., 1, -j, 0, ...)/√(j(j+1))``,
    which keep the centre of mass fixed.
    """
    import sympy as sp

    U = sp.zeros(n, n)
    for i in range(n):
        U[i, 0] = 1 / sp.sqrt(n)
    for j in range(1, n):
        for i in range(j):
            U[i, j] = 1 / sp.sqrt(j * (j + 1))
        U[j, j] = -j / sp.sqrt(j * (j + 1))
    return U


@cached(maxsize=128)
def translation_basis_matrix(lattice: Lattice) -> sp.Matrix:
    r"""D(q) in the basis of centre-of-mass and relative motions, written stably.

    With ``U = translation_basis(n)`` and site-gauge :math:`D_s`, this is
    :math:`D' = (U\otimes 1_2)^T D_s (U\otimes 1_2)`. Each bond adds
    :math:`(a' a'^\dagger)\otimes K` where :math:`a = e_\alpha - e^{-i\varphi}e_\beta`
    and :math:`a' = U^T a`; the centre-of-mass component of :math:`a'` is
    :math:`(1 - e^{-i\varphi})/\sqrt n = 2i\sin(\varphi/2)e^{-i\varphi/2}/\sqrt n`, so
    the translation block is :math:`O(q^2)` and the coupling block :math:`O(q)` *entry by
    entry*, with no cancellation left between blocks. Index ``2 j + i`` for basis vector
    ``j`` (``j = 0`` the centre of mass) and Cartesian ``i``.

    Returns
    -------
    sympy.ImmutableMatrix, shape (2n, 2n)
    """
    import sympy as sp

    n = lattice.n_sites
    U = translation_basis(n)
    qx, qy = wavevector_symbols()

    def factors(bond, a_idx, b_idx, d):
        phi = conventions.BLOCH_SIGN * (qx * d[0] + qy * d[1])
        small = 2 * sp.I * sp.sin(phi / 2) * sp.exp(-sp.I * phi / 2)  # 1 - e^{-iφ}, stably
        if a_idx == b_idx:
            ap = [small * U[a_idx, j] for j in range(n)]
        else:
            ap = [small / sp.sqrt(n)] + [U[a_idx, j] - sp.exp(-sp.I * phi) * U[b_idx, j] for j in range(1, n)]
        return {(r, c): ap[r] * sp.conjugate(ap[c]) for r in range(n) for c in range(n)}

    return _assemble(lattice, factors)

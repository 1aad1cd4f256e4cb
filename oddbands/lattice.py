"""Lattices of odd springs as small frozen value objects.

A :class:`Lattice` is two primitive vectors, a basis of :class:`Site` s and a list of
:class:`Bond` s. Geometry is stored exactly (sympy numbers) so that the symbolic dynamical
matrix and the Cauchy–Born moduli come out exact; floats are accepted and kept as floats.
Every bond's rest length is its geometric length in the undeformed lattice, so the
lattice is a force-free rest state of the force law in :mod:`oddbands.conventions`.

A bond carries the *names* of its spring constant and odd constant. All bonds of one
family share a pair of names; numbers are supplied later, when a matrix is evaluated.

**Deferred lattices.** The library's factories (:mod:`oddbands.library`) return lattices
whose exact (sympy) geometry is built on first access of ``vectors`` or ``sites``: name,
bonds, sites' names, parameters, float geometry, hash and the exact key text of
:meth:`Lattice.exact_text` come from the factory's call without importing sympy (~0.3 s
of a fresh process), so a first ``spectrum`` whose kernel is on disk need not import it.
Such a lattice equals, hashes, prints and pickles like the one built eagerly; the first
access of its geometry builds and validates exactly that one.

The exact numbers of user input and their correct rounding (:func:`correctly_rounded`,
:class:`LatticeError`) live in :mod:`oddbands._exact` and are re-exported here, their home.
"""
from __future__ import annotations

import math
import numbers
import threading
from dataclasses import dataclass, field
from typing import NamedTuple

from ._cache import cached
from ._exact import LatticeError, _number, _vector, correctly_rounded  # noqa: F401 (re-exported: their home)

__all__ = ["Site", "Bond", "Lattice", "LatticeError", "mirrored", "rotated"]

#: Serialises the exact builds of deferred lattices (re-entrant: a factory's build may
#: compare or build other library lattices).
_BUILD_LOCK = threading.RLock()

#: Names no parameter may take, because results, code or signatures already use them:
#: dims, coords and variables of results (a parameter sweeps a dim of its own name), the
#: keyword arguments of the functions that take ``**params`` (``spectrum(..., omega=...)``),
#: and the strain and internal-displacement symbols of :mod:`oddbands.moduli`.
#: Also reserved (see :func:`reserved_name`): Python keywords, names starting with ``_``
#: or ``u_``/``w_``, and every public name of sympy and numpy (``sin``, ``exp``, ``sqrt``,
#: ``pi``, ``I``, ``E``, ...), which the generated numeric code calls by name.
RESERVED = frozenset({
    # wavevector, result dims, coords and variables
    "q", "q1", "q2", "q3", "qx", "qy", "xy", "reim", "band", "component", "site", "axis", "s", "n",
    "time", "kind", "eigenvalue", "omega", "right", "left", "t",
    # keyword arguments of functions taking **params
    "accurate_gamma", "amplitude", "atol", "ax", "blowup_threshold", "bracket", "bulk", "cell", "cells",
    "centre", "check_every", "check_sample", "chunks", "clamped", "client", "compute", "connect",
    "ds", "dt", "fast", "force", "gamma", "gauge", "lattice", "law", "mass", "method", "n0", "n_max",
    "n_scan", "n_steps", "observe", "part", "path", "plane", "progress", "q_index", "r_max", "radius",
    "record_every", "refine", "relax", "rtol", "sample", "strain", "stress", "t_final", "times", "u",
    "u0", "v0", "vary", "vectors", "verify", "diagnose",
    "over", "region", "n_grid", "activity", "inertia", "odd", "stiffness", "ends", "n_modes", "length",
    "target", "winding", "lambda_ref", "max_n", "beam_cut", "direction", "edges", "family", "n_q",
    "width", "widths", "xtol", "continuum", "deformation", "panels", "quadrature", "strict",
    "error_bound", "q_par", "q_hint", "q_min", "h", "names", "coord",
    # dims, variables and attrs keys of the EP, classification, threshold and stability
    # results (oddbands.exceptional, spectra.stability): a constant so named would collide
    "ep", "point", "charge", "petermann", "splitting_exponent", "phase_rigidity", "condition",
    "value", "error", "raw", "segment", "residual", "splitting", "splitting_error",
    "pair_discriminant", "discriminant", "critical_ratio", "waves", "exceptional", "diabolic",
    "unstable", "marginal", "verdict", "min_re", "max_abs", "stable", "converged", "grid",
    "conventions", "fixed", "message", "rejected", "seeds", "n_grid_checked", "real_lines",
    "real_on_scan", "real_characteristic_polynomial", "clipped_to_path", "parameters", "swept",
    "tick_labels", "band_order", "flag_values", "flag_meanings", "atol",
    # keyword, dims, coords, variables and attrs of strip and open-chain spectra (oddbands.strips,
    # oddbands.skin): a scalar constant becomes a coord of its name there
    "edge_depth", "edge", "edge_weight", "localisation_length", "period", "strip", "mode", "norm2", "profile",
    "predicted_end", "skin", "solver", "ticks", "definition", "units", "long_name",
})


@cached(maxsize=1)
def _namespace():
    """Public names of sympy and numpy (on first use: a deferred library lattice never needs it)."""
    import numpy
    import sympy as sp

    names = {n for n in dir(sp) if not n.startswith("_")} | {n for n in dir(numpy) if not n.startswith("_")}
    return frozenset(names)


def reserved_name(name):
    """Why ``name`` cannot be a parameter name, or ``None`` if it can."""
    import keyword

    if name in RESERVED:
        return "it is a dim, coordinate or keyword argument name"
    if keyword.iskeyword(name):
        return "it is a Python keyword"
    if name.startswith(("_", "u_", "w_")):
        return "names starting with '_', 'u_' or 'w_' are internal symbols"
    if name in _namespace():
        return "it is a sympy/numpy name that the generated code calls (sin, cos, exp, sqrt, pi, I, E, ...)"
    return None


@dataclass(frozen=True)
class Site:
    """A particle of the basis.

    Parameters
    ----------
    name : str
        Unique label within the lattice.
    position : pair of numbers
        Cartesian position in the unit cell at the origin.
    """

    name: str
    position: tuple

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise LatticeError(f"site name must be a non-empty string, got {self.name!r}")
        object.__setattr__(self, "position", _vector(self.position, f"position of site {self.name!r}"))


@dataclass(frozen=True)
class Bond:
    """An odd spring from site ``tail`` in cell 0 to site ``head`` in cell ``cell``.

    The bond vector is ``d = r_head + cell[0] a1 + cell[1] a2 - r_tail``; the rest length
    is ``|d|``. The force law (``oddbands.conventions``, item 2) is symmetric under
    swapping the ends, so the direction only fixes which cell the head is in.

    Parameters
    ----------
    tail, head : str
        Site names.
    cell : pair of int
        Cell of the head, in units of the primitive vectors.
    k, ko : str
        Names of the spring constant and odd spring constant of this bond's family.
    """

    tail: str
    head: str
    cell: tuple = (0, 0)
    k: str = "k"
    ko: str = "ko"

    def __post_init__(self):
        cell = tuple(self.cell)
        if len(cell) != 2 or not all(isinstance(c, numbers.Integral) and not isinstance(c, bool) for c in cell):
            raise LatticeError(f"bond cell must be a pair of integers, got {self.cell!r}")
        object.__setattr__(self, "cell", tuple(int(c) for c in cell))
        for role in ("k", "ko"):
            name = getattr(self, role)
            if not isinstance(name, str) or not name.isidentifier():
                raise LatticeError(f"bond parameter name {role}={name!r} must be a Python identifier")
            why = reserved_name(name)
            if why:
                raise LatticeError(
                    f"bond parameter name {name!r} is reserved: {why}. Reserved are {sorted(RESERVED)}, "
                    "Python keywords, names starting with '_', 'u_' or 'w_', and every public sympy "
                    "or numpy name")
        if self.k == self.ko:
            raise LatticeError(f"a bond's k and ko must have different names, both are {self.k!r}")

    def key(self):
        """Orientation-free identity: the same spring written from either end."""
        fwd = (self.tail, self.head, self.cell)
        rev = (self.head, self.tail, (-self.cell[0], -self.cell[1]))
        return min(fwd, rev)


@dataclass(frozen=True)
class Lattice:
    """A periodic 2D lattice of particles joined by odd springs.

    Parameters
    ----------
    vectors : pair of pairs of numbers
        Primitive vectors ``a1, a2`` (Cartesian).
    sites : sequence of Site
    bonds : sequence of Bond
    name : str, optional
        Label recorded in results.

    Raises
    ------
    LatticeError
        Degenerate or non-finite primitive vectors, duplicate site names, a bond to an
        unknown site, a zero-length or duplicate bond, or parameter names used
        inconsistently between families.
    """

    vectors: tuple
    sites: tuple
    bonds: tuple
    name: str = field(default="lattice")

    def __post_init__(self):
        vecs = tuple(self.vectors)
        if len(vecs) != 2:
            raise LatticeError(f"a 2D lattice needs 2 primitive vectors, got {len(vecs)}")
        vecs = tuple(_vector(v, f"primitive vector a{i + 1}") for i, v in enumerate(vecs))
        a1, a2 = (tuple(float(c) for c in v) for v in vecs)
        # judge degeneracy in units of the longest component: at lengths 1e±200 the raw
        # cross product over- or underflows (valid lattices span 1e-300..1e300)
        unit = max(abs(c) for c in a1 + a2) or 1.0
        u1, u2 = (tuple(c / unit for c in v) for v in (a1, a2))
        cross = u1[0] * u2[1] - u1[1] * u2[0]
        if abs(cross) <= 1e-12 * math.hypot(*u1) * math.hypot(*u2) or cross == 0:
            raise LatticeError(f"primitive vectors {a1} and {a2} are degenerate (zero cell area)")
        object.__setattr__(self, "vectors", vecs)

        sites = tuple(self.sites)
        if not sites:
            raise LatticeError("a lattice needs at least one site")
        for s in sites:
            if not isinstance(s, Site):
                raise TypeError(f"sites must be Site objects, got {type(s).__name__}")
        names = [s.name for s in sites]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise LatticeError(f"duplicate site names: {sorted(dup)}")
        object.__setattr__(self, "sites", sites)

        bonds = tuple(self.bonds)
        if not bonds:
            raise LatticeError("a lattice needs at least one bond")
        seen = {}
        families = {}
        for b in bonds:
            if not isinstance(b, Bond):
                raise TypeError(f"bonds must be Bond objects, got {type(b).__name__}")
            for end in (b.tail, b.head):
                if end not in names:
                    raise LatticeError(f"bond {b} refers to unknown site {end!r}; sites are {names}")
            d = self.bond_vector(b)
            if math.hypot(*map(float, d)) <= 1e-12 * min(math.hypot(*a1), math.hypot(*a2)):
                raise LatticeError(f"bond {b} has zero length (its ends coincide)")
            if b.key() in seen:
                raise LatticeError(f"duplicate bond: {b} is the same spring as {seen[b.key()]}")
            seen[b.key()] = b
            if families.setdefault(b.k, b.ko) != b.ko:
                raise LatticeError(
                    f"spring constant {b.k!r} is paired with odd constants "
                    f"{families[b.k]!r} and {b.ko!r}; one pair per bond family"
                )
        overlap = set(families) & set(families.values())
        if overlap:
            raise LatticeError(f"names {sorted(overlap)} are used both as k and as ko")
        kos = list(families.values())
        dup_ko = {n for n in kos if kos.count(n) > 1}
        if dup_ko:
            raise LatticeError(f"odd constants {sorted(dup_ko)} are shared by several k families")
        object.__setattr__(self, "bonds", bonds)

    # -- identity: cheap for deferred lattices, the same answers as the exact fields -------------
    def __eq__(self, other):
        # the dataclass's field-by-field equality, ordered so that a deferred lattice (library)
        # builds its sympy geometry only when name, bonds and site names agree and the factory
        # calls differ
        if other is self:
            return True
        if other.__class__ is not self.__class__:
            return NotImplemented
        if (self.name, self.bonds, self.site_names) != (other.name, other.bonds, other.site_names):
            return False
        mine, theirs = self.__dict__.get("_recipe"), other.__dict__.get("_recipe")
        if mine is not None and theirs is not None:
            if mine.key == theirs.key:
                return True  # one factory call: one exact lattice
            floats = ((mine.float_vectors, mine.float_positions), (theirs.float_vectors, theirs.float_positions))
            if None not in floats[0] + floats[1] and floats[0] != floats[1]:
                return False  # correctly rounded values differ only where the exact ones do
        return (self.vectors, self.sites) == (other.vectors, other.sites)

    def __hash__(self):
        # equal lattices have equal names, bonds, site names and exact geometry, so equal
        # correctly rounded float geometry: a valid hash that tells apart lattices of one
        # topology (triangular(1), triangular(2)) without hashing sympy numbers (that cost
        # more than a one-point kernel call). Computed once per object (a library lattice's
        # floats come with its recipe, no geometry is built).
        h = self.__dict__.get("_hash")
        if h is None:
            recipe = self.__dict__.get("_recipe")
            if recipe is not None and recipe.float_vectors is not None and recipe.float_positions is not None:
                floats = (recipe.float_vectors, recipe.float_positions)  # the same tuples, no numpy
            else:
                floats = (tuple(map(tuple, self.float_vectors().tolist())),
                          tuple(map(tuple, self.float_positions().tolist())))
            h = hash((self.name, self.bonds, self.site_names, floats))
            object.__setattr__(self, "_hash", h)
        return h

    def __getstate__(self):
        # the cached hash is of this process's string hashes (PYTHONHASHSEED): not pickled
        state = dict(self.__dict__)
        state.pop("_hash", None)
        return state

    def __getattr__(self, attr):
        # reached only for attributes not set: the exact geometry of a deferred lattice
        # (another thread may have built it since the lookup failed: build under a lock with a
        # second check, and hand out what is stored, so every thread gets the same objects)
        if attr in ("vectors", "sites") and "_recipe" in self.__dict__:
            if "sites" not in self.__dict__:
                with _BUILD_LOCK:
                    if "sites" not in self.__dict__:
                        self._build_exact()
            return self.__dict__[attr]
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {attr!r}")

    @classmethod
    def _deferred(cls, recipe, bonds, name):
        """A lattice whose ``vectors`` and ``sites`` are built by ``recipe.build()`` on first access
        (:class:`Recipe`; the library's factories, which pass only inputs that build a valid lattice)."""
        lat = object.__new__(cls)
        for attr, value in (("bonds", tuple(bonds)), ("name", name), ("_recipe", recipe)):
            object.__setattr__(lat, attr, value)
        return lat

    def _build_exact(self):
        full = self._recipe.build()
        if (full.name, full.bonds, full.site_names) != (self.name, self.bonds, self._recipe.site_names):
            raise RuntimeError(f"the factory of {self.name!r} built a different lattice than it described")
        object.__setattr__(self, "vectors", full.vectors)
        object.__setattr__(self, "sites", full.sites)

    def exact_text(self):
        """Exact text of the lattice (the key of its generated kernels on disk, ``oddbands.fast``).

        A library lattice: its factory call (:class:`Recipe`), without sympy. Any other: the
        ``srepr`` of its geometry (floats to all bits) and its site and bond lists.
        """
        recipe = self.__dict__.get("_recipe")
        if recipe is not None:
            return recipe.key
        import sympy as sp

        parts = [sp.srepr(tuple(self.vectors))]
        parts += [f"{s.name}:{sp.srepr(tuple(s.position))}" for s in self.sites]
        parts += [f"{b.tail}>{b.head}@{tuple(b.cell)}:{b.k},{b.ko}" for b in self.bonds]
        return "\n".join(parts)

    # -- derived geometry -------------------------------------------------------------
    @property
    def site_names(self):
        """Site names in basis order."""
        if "sites" in self.__dict__ or "_recipe" not in self.__dict__:
            return tuple(s.name for s in self.sites)
        return self._recipe.site_names

    @property
    def n_sites(self):
        return len(self.site_names)

    @property
    def dim(self):
        """Size of the dynamical matrix, ``2 * n_sites``."""
        return 2 * self.n_sites

    def site_index(self, name):
        for i, s in enumerate(self.site_names):
            if s == name:
                return i
        raise LatticeError(f"unknown site {name!r}")

    def cell_vector(self, cell):
        """Exact Cartesian ``n1 a1 + n2 a2``."""
        (a1x, a1y), (a2x, a2y) = self.vectors
        return (cell[0] * a1x + cell[1] * a2x, cell[0] * a1y + cell[1] * a2y)

    def bond_vector(self, bond):
        """Exact rest bond vector ``d`` of ``bond`` (head minus tail)."""
        import sympy as sp

        rt = self.sites[self.site_index(bond.tail)].position
        rh = self.sites[self.site_index(bond.head)].position
        R = self.cell_vector(bond.cell)
        return tuple(sp.expand(rh[i] + R[i] - rt[i]) for i in range(2))

    @property
    def families(self):
        """Bond families as ``{k_name: ko_name}``, in order of first appearance."""
        fam = {}
        for b in self.bonds:
            fam.setdefault(b.k, b.ko)
        return fam

    @property
    def parameters(self):
        """All parameter names, sorted (the order lambdified functions take them)."""
        return tuple(sorted(set(self.families) | set(self.families.values())))

    @property
    def area(self):
        """Exact unit-cell area ``|a1 × a2|``."""
        import sympy as sp

        (a1x, a1y), (a2x, a2y) = self.vectors
        return sp.Abs(a1x * a2y - a1y * a2x)

    def float_vectors(self):
        """Primitive vectors (2, 2) as floats, each the exact value correctly rounded."""
        import numpy as np

        recipe = self.__dict__.get("_recipe")
        if recipe is not None and recipe.float_vectors is not None:
            return np.array(recipe.float_vectors)
        return np.array([[correctly_rounded(c) for c in v] for v in self.vectors])

    def float_bond_vectors(self):
        """Rest bond vectors d (n_bonds, 2), head minus tail, as floats: each exact coordinate
        correctly rounded (a library lattice's from its recipe, without sympy)."""
        import numpy as np

        recipe = self.__dict__.get("_recipe")
        if recipe is not None and recipe.float_bonds is not None:
            return np.array(recipe.float_bonds, dtype=float).reshape(-1, 2)
        return np.array([[correctly_rounded(c) for c in self.bond_vector(b)] for b in self.bonds],
                        dtype=float).reshape(-1, 2)

    def float_positions(self):
        """Site positions (n_sites, 2) as floats, each the exact value correctly rounded."""
        import numpy as np

        recipe = self.__dict__.get("_recipe")
        if recipe is not None and recipe.float_positions is not None:
            return np.array(recipe.float_positions)
        return np.array([[correctly_rounded(c) for c in s.position] for s in self.sites])


class Recipe(NamedTuple):
    """How a library factory builds a lattice (:meth:`Lattice._deferred`).

    Attributes
    ----------
    key : str
        Exact text of the call (factory, exact arguments, fingerprint of the sources that turn
        it into geometry): equal keys build equal lattices.
    build : callable
        ``build() -> Lattice``, the exact (sympy) lattice; picklable (a partial of a module
        function).
    site_names : tuple of str
    float_vectors, float_positions, float_bonds : tuple of tuples of float, or None
        The exact geometry (primitive vectors, site positions, rest bond vectors) correctly
        rounded (None: taken from the exact lattice).
    """

    key: str
    build: object
    site_names: tuple
    float_vectors: tuple | None = None
    float_positions: tuple | None = None
    float_bonds: tuple | None = None


def _transform(lattice, matrix, name):
    def apply(v):
        return (matrix[0][0] * v[0] + matrix[0][1] * v[1], matrix[1][0] * v[0] + matrix[1][1] * v[1])

    return Lattice(
        vectors=tuple(apply(v) for v in lattice.vectors),
        sites=tuple(Site(s.name, apply(s.position)) for s in lattice.sites),
        bonds=lattice.bonds,
        name=name,
    )


def mirrored(lattice):
    """The mirror image ``x -> -x`` of ``lattice`` (same bonds and parameter names).

    A mirror is improper, so it maps the odd constants ``ko -> -ko``: the dynamical matrix
    obeys ``D_mirror(P q; k, ko) = P D(q; k, -ko) P`` with ``P = diag(-1, 1)`` per site.
    """
    return _transform(lattice, ((-1, 0), (0, 1)), f"mirror({lattice.name})")


def rotated(lattice, angle):
    """``lattice`` rotated counter-clockwise by ``angle`` (radians, number or sympy)."""
    import sympy as sp

    angle = _number(angle, "rotation angle")
    c, s = sp.cos(angle), sp.sin(angle)
    return _transform(lattice, ((c, -s), (s, c)), f"rotate({lattice.name}, {angle})")

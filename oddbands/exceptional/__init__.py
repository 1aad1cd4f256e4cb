r"""Exceptional points: discriminants, classification, location, thresholds and charge.

The discriminant of the characteristic polynomial of D(q),
:math:`\mathrm{Disc} = \prod_{i<j}(\lambda_i - \lambda_j)^2`, vanishes where two
eigenvalues coalesce. For a real characteristic polynomial (every library lattice: single
sites give a real D(q), the others are inversion symmetric;
:func:`real_characteristic_polynomial` decides it per lattice) it is real, EPs have
codimension 1, and a coalescing pair is a complex pair (waves) where its factor is negative
and a real pair (overdamped) where it is positive. For a complex one (a lattice without
inversion symmetry) Disc is complex, EPs have codimension 2 (points in a plane, with a
charge), and :func:`find_exceptional_points` searches two coordinates.

Near an exceptional point (EP) the eigenvalues themselves are ill-conditioned (errors
:math:`\sim\sqrt{\epsilon}\|D\|`), so the discriminant is never formed from them naively:

* 2x2: :math:`(D_{00} - D_{11})^2 + 4D_{01}D_{10}` straight from the entries (not
  :math:`\mathrm{tr}^2 - 4\det`, which cancels), with the stable sin² entries of D.
* n x n: the coalescing pair's factor is the 2x2 discriminant of the compression
  :math:`B = Q_2^\dagger D Q_2` onto the pair's invariant subspace (ordered Schur
  vectors). That subspace is well conditioned even at the EP, so the factor has absolute
  error :math:`O(\epsilon\|D\|^2)`; the other factors are differences of well-separated
  eigenvalues.

Point classes (``KINDS``): overdamped (real, distinct), waves (a complex pair),
exceptional (a coalescent, non-diagonalisable pair), diabolic (coalescent and
diagonalisable, e.g. Γ, or the triangular K point at k^o = 0), unstable (Re λ < 0).

Modules, one job each: :mod:`.polynomial` (the case of the characteristic polynomial
and the stable discriminant), :mod:`.judge` (verdicts and certificates against error
bounds), :mod:`.kinds` (point kinds), :mod:`.scan` (the 1-D certified sign-change
search) with :mod:`.affine` (a 2x2 constant scan in closed form), :mod:`.cells`,
:mod:`.real_lines` and :mod:`.plane` (the 2-D search), :mod:`.locate`
(:func:`find_exceptional_points`), :mod:`.thresholds` (:func:`critical_ratio`),
:mod:`.regions` (wave region, its area, the EP lines), :mod:`.charge` (winding),
:mod:`.results` (warnings and result Datasets).
"""
from __future__ import annotations

# Everything other modules, tests and notebooks import from oddbands.exceptional, private
# names included, stays importable from here.
from .cells import NEAR_ZERO, NEAR_ZERO_RATIO, SUBDIVIDE, _near_zero, _subdivide
from .charge import discriminant_winding, ep_charge
from .kinds import classify
from .judge import (EXPONENT_TOL, KINDS, _certify, _classify_matrix, _judge, _matrix_bounds, _reference_scale,
                    ep_signatures)
from .locate import find_exceptional_points
from .plane import STABLE_MAX_FACTOR, _find_2d, _same_points
from .polynomial import (_bond_keys, _complex_witness, _dims, _disc2, _indicator, _pair_block,
                         _wave_indicator_from_eigs, discriminant, discriminant_values, pair_discriminant,
                         real_characteristic_polynomial)
from .real_lines import _line_roots, _real_lines, _snap_to_real_line
from .regions import _negative_fraction, ep_contour, wave_fraction, wave_region
from .results import CodimensionWarning, ConvergenceWarning, _ep_dataset
from .scan import _find_1d, _path_point, _real_on_scan, sign_change_roots
from .thresholds import COALESCE_RTOL, _critical_at, _critical_many, _ratio_params, _require_real, critical_ratio

__all__ = [
    "real_characteristic_polynomial", "KINDS", "discriminant", "discriminant_values", "pair_discriminant", "classify",
    "find_exceptional_points", "CodimensionWarning", "ep_signatures", "critical_ratio", "wave_region", "wave_fraction",
    "ConvergenceWarning", "ep_contour", "discriminant_winding", "ep_charge",
]

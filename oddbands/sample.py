r"""Finite samples and their forces: re-exports of :mod:`oddbands.geometry` (the sample, its
wavevectors and Bloch waves) and :mod:`oddbands.forces` (the pair law and its linearisation).

Kept so that ``from oddbands.sample import finite_sample`` and friends keep working; new
code imports from the two modules directly.
"""
from .forces import LAWS, bond_constants, force_law, force_matrix, nonlinear_forces
from .geometry import (CELLS, LAYER_RTOL, Sample, SampleError, allowed_wavevectors, bloch_wave, check_displacement,
                       edge_sites, finite_sample, rectangular_supercell, wavevector, wavevector_index)


__all__ = [
    "Sample", "SampleError", "finite_sample", "rectangular_supercell", "edge_sites",
    "wavevector", "wavevector_index", "allowed_wavevectors", "bloch_wave",
    "bond_constants", "force_matrix", "nonlinear_forces", "force_law",
]

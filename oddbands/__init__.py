"""oddbands: spectra, exceptional points and moduli of 2D lattices of odd springs.

The data flows one way: lattice -> symbolic D(q) -> numeric sweep -> analysis -> figure.
Every sign and normalisation is in :mod:`oddbands.conventions`.
"""
from . import conventions
from . import checks, continuum, dynamics, exceptional, sample
from .dynamics import (BlowUp, LinearlyUnstable, fit_strain, linear_stability, plane_wave_frequency,
                       propagate_exact, run, static_response, uniaxial_compression, uniaxial_load)
from .sample import (Sample, SampleError, allowed_wavevectors, bloch_wave, edge_sites, finite_sample,
                     force_law, force_matrix, nonlinear_forces, rectangular_supercell, wavevector)
from .exceptional import (classify, critical_ratio, find_exceptional_points, real_characteristic_polynomial,
                          wave_fraction)
from .checks import check
from . import inertia
from .inertia import (inertial_bands, inertial_exceptional_points, inertial_phase_diagram, inertial_spectrum,
                      inertial_stability)
from .cauchy_born import CauchyBornError, cauchy_born, long_wavelength_matrix
from .bz import bz_grid, bz_path, high_symmetry_points, reciprocal_vectors
from .lattice import Bond, Lattice, LatticeError, Site, mirrored, rotated
from .library import honeycomb, kagome, square, triangular
from .numeric import (NumericDynamicalMatrix, ParameterError, numeric_dynamical_matrix,
                      reference_dynamical_matrix)
from .plotting import plot_bands
from .spectrum import bands, spectrum, stability
from .symbolic import dynamical_matrix, parameter_symbol, qx, qy
from . import work
from .work import work_cycle
from .strips import Strip, strip
from .edges import bulk_threshold, edge_threshold, open_spectrum, spectral_winding

__version__ = "0.1.0"

__all__ = [
    "conventions", "Bond", "Lattice", "LatticeError", "Site", "mirrored", "rotated",
    "triangular", "honeycomb", "square", "kagome",
    "dynamical_matrix", "parameter_symbol", "qx", "qy",
    "NumericDynamicalMatrix", "ParameterError", "numeric_dynamical_matrix", "reference_dynamical_matrix",
    "reciprocal_vectors", "high_symmetry_points", "bz_path", "bz_grid",
    "spectrum", "bands", "stability", "plot_bands",
    "cauchy_born", "CauchyBornError", "long_wavelength_matrix", "check", "checks", "continuum",
    "exceptional", "classify", "critical_ratio", "find_exceptional_points", "wave_fraction",
    "real_characteristic_polynomial",
    "dynamics", "sample", "Sample", "SampleError", "finite_sample", "rectangular_supercell", "edge_sites",
    "wavevector", "allowed_wavevectors", "bloch_wave", "force_law", "force_matrix", "nonlinear_forces",
    "run", "propagate_exact", "plane_wave_frequency", "linear_stability", "static_response",
    "fit_strain", "uniaxial_load", "uniaxial_compression", "BlowUp", "LinearlyUnstable",
    "work", "work_cycle",
    "inertia", "inertial_spectrum", "inertial_bands", "inertial_stability", "inertial_exceptional_points",
    "inertial_phase_diagram",
    "Strip", "strip", "edge_threshold", "bulk_threshold", "spectral_winding", "open_spectrum",
]

"""oddbands: spectra, exceptional points and moduli of 2D lattices of odd springs.

The data flows one way: lattice -> symbolic D(q) -> numeric sweep -> analysis -> figure.
Every sign and normalisation is in :mod:`oddbands.conventions`.

Submodules and public names are imported on first use (module ``__getattr__``, PEP 562),
so ``import oddbands`` stays cheap: sympy, xarray, scipy and numba load only when a
function that needs them is first touched.
"""
import sys as _sys
import types as _types
from importlib import import_module as _import_module

from . import conventions

__version__ = "0.1.0"

#: public name -> submodule that defines it
_NAMES = {
    "dynamics": ("BlowUp", "LinearlyUnstable", "fit_strain", "linear_stability", "plane_wave_frequency",
                 "propagate_exact", "run", "static_response", "uniaxial_compression", "uniaxial_load"),
    "sample": ("Sample", "SampleError", "allowed_wavevectors", "bloch_wave", "edge_sites", "finite_sample",
               "force_law", "force_matrix", "nonlinear_forces", "rectangular_supercell", "wavevector"),
    "exceptional": ("classify", "critical_ratio", "find_exceptional_points", "real_characteristic_polynomial",
                    "wave_fraction"),
    "inertia": ("inertial_bands", "inertial_exceptional_points", "inertial_phase_diagram", "inertial_spectrum",
                "inertial_stability"),
    "work": ("work_cycle",),
    "strips": ("Strip", "strip"),
    "edges": ("bulk_threshold", "edge_threshold", "open_spectrum", "spectral_winding"),
    "checks": ("check",),
    "moduli": ("CauchyBornError", "cauchy_born", "long_wavelength_matrix"),
    "bz": ("bz_grid", "bz_path", "high_symmetry_points", "reciprocal_vectors"),
    "lattice": ("Bond", "Lattice", "LatticeError", "Site", "mirrored", "rotated"),
    "library": ("honeycomb", "kagome", "square", "triangular"),
    "numeric": ("NumericDynamicalMatrix", "ParameterError", "numeric_dynamical_matrix",
                "reference_dynamical_matrix"),
    "plotting": ("plot_bands",),
    "spectra": ("bands", "spectrum", "stability"),
    "symbolic": ("dynamical_matrix", "parameter_symbol", "qx", "qy"),
}
_WHERE = {name: mod for mod, names in _NAMES.items() for name in names}
#: submodules reachable as attributes (``oddbands.dynamics`` ...), imported on first access
_SUBMODULES = ("accuracy", "bz", "checks", "cli", "connection", "continuum", "conventions",
               "dynamics", "edges", "exceptional", "fast", "figures", "inertia", "lattice", "library", "moduli",
               "numeric", "plotting", "sample", "spectra", "stepper", "storage", "strips", "sweep", "symbolic", "work")


#: names that are both a submodule and the function it exports: the function wins, as it did
#: with eager imports (the import system would otherwise bind the submodule over it)
_SHADOWED = frozenset(n for n in _WHERE if n in _SUBMODULES)


class _Package(_types.ModuleType):
    def __setattr__(self, name, value):
        if name in _SHADOWED and isinstance(value, _types.ModuleType):
            return  # the submodule stays reachable through sys.modules
        super().__setattr__(name, value)


def __getattr__(name):
    mod = _WHERE.get(name)
    if mod is not None:
        value = getattr(_import_module(f".{mod}", __name__), name)
    elif name in _SUBMODULES:
        value = _import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module 'oddbands' has no attribute {name!r}")
    globals()[name] = value  # later lookups skip this function
    return value


_sys.modules[__name__].__class__ = _Package


def __dir__():
    return sorted(set(globals()) | set(_WHERE) | set(_SUBMODULES))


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

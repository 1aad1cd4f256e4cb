"""oddbands: spectra, exceptional points and moduli of 2D lattices of odd springs.

The data flows one way: lattice -> symbolic D(q) -> numeric evaluator -> spectra and
sweeps -> analysis -> figures (``docs/ARCHITECTURE.md``). Every sign and normalisation is
in :mod:`oddbands.conventions`.

The top level is the front door: the names a user needs, grouped below. Everything else
lives in the submodule that owns it (``from oddbands.dynamics import run``); any submodule
or subpackage is reachable as an attribute (``oddbands.edges``). Names and submodules are
imported on first use (module ``__getattr__``, PEP 562), so ``import oddbands`` stays
cheap: sympy, xarray, scipy and numba load only when a function that needs them is first
touched.
"""
import importlib.util as _util
import sys as _sys
import types as _types
import warnings as _warnings
from importlib import import_module as _import_module

from . import conventions

__version__ = "0.1.0"

#: the front door: public name -> submodule that defines it
_FRONT = {
    # lattices: frozen value objects and the library of one-line factories
    **dict.fromkeys(("Lattice", "Site", "Bond"), "lattice"),
    **dict.fromkeys(("triangular", "honeycomb", "square", "kagome"), "library"),
    # symbolic D(q): the exact sympy matrix and its wavevector symbols
    **dict.fromkeys(("dynamical_matrix", "qx", "qy"), "symbolic"),
    # zone: high-symmetry points, labelled paths and grids of wavevectors
    **dict.fromkeys(("high_symmetry_points", "bz_path", "bz_grid"), "bz"),
    # spectra: eigenvalues (and vectors) over wavevectors and parameters; the least-stable mode
    **dict.fromkeys(("spectrum", "bands", "stability"), "spectra"),
    # exceptional points: where waves set in, and the threshold and zone share of waves
    **dict.fromkeys(("find_exceptional_points", "critical_ratio", "wave_fraction", "classify",
                     "real_characteristic_polynomial"), "exceptional"),
    # moduli and claims: Cauchy-Born moduli from forces; the paper's printed claims checked
    "cauchy_born": "moduli",
    "check": "checks",
    # experiments on finite samples and strain cycles
    **dict.fromkeys(("plane_wave_frequency", "uniaxial_compression"), "dynamics"),
    "work_cycle": "work",
    # strips and edges: ribbons, edge instabilities, the skin effect
    "strip": "strips",
    **dict.fromkeys(("edge_threshold", "spectral_winding", "open_spectrum"), "edges"),
    # inertia: M u'' + Gamma u' = -D u
    **dict.fromkeys(("inertial_spectrum", "inertial_stability"), "inertia"),
    # plotting
    "plot_bands": "plotting",
}

#: exported at the top level before the front door; reachable there for one release with a
#: DeprecationWarning naming the module that owns it (name -> that module)
_DEPRECATED = {
    **dict.fromkeys(("BlowUp", "LinearlyUnstable", "fit_strain", "linear_stability", "propagate_exact", "run",
                     "static_response", "uniaxial_load"), "dynamics"),
    **dict.fromkeys(("Sample", "SampleError", "allowed_wavevectors", "bloch_wave", "edge_sites", "finite_sample",
                     "force_law", "force_matrix", "nonlinear_forces", "rectangular_supercell", "wavevector"),
                    "sample"),
    **dict.fromkeys(("inertial_bands", "inertial_exceptional_points", "inertial_phase_diagram"), "inertia"),
    "Strip": "strips",
    "bulk_threshold": "edges",
    **dict.fromkeys(("CauchyBornError", "long_wavelength_matrix"), "moduli"),
    "reciprocal_vectors": "bz",
    **dict.fromkeys(("LatticeError", "mirrored", "rotated"), "lattice"),
    **dict.fromkeys(("NumericDynamicalMatrix", "ParameterError", "numeric_dynamical_matrix",
                     "reference_dynamical_matrix"), "numeric"),
    "parameter_symbol": "symbolic",
}

__all__ = ["conventions", *_FRONT]


class _Package(_types.ModuleType):
    """The package module; importing a submodule never rebinds a public name.

    The import system sets ``oddbands.<name>`` to each submodule it loads; a submodule
    named like a public function (``spectrum`` before it was renamed ``spectra``) would
    then shadow the function. Public names keep their value.
    """

    def __setattr__(self, name, value):
        if (name in _FRONT or name in _DEPRECATED) and isinstance(value, _types.ModuleType):
            return  # the submodule stays reachable through sys.modules
        super().__setattr__(name, value)


def _is_submodule(name):
    """True when ``oddbands/<name>.py`` or ``oddbands/<name>/`` exists (found, not imported)."""
    if not name.isidentifier() or name.startswith("__"):
        return False
    return _util.find_spec(f"{__name__}.{name}") is not None


def _import_probe():
    """True when ``__getattr__`` is called by the import system's ``hasattr`` check of a
    ``from oddbands import name`` (``importlib._bootstrap._handle_fromlist``), which the
    statement follows with its own lookup: warning on both warned twice for one use."""
    caller = _sys._getframe(2).f_code
    return caller.co_name == "_handle_fromlist" and "importlib" in caller.co_filename


def __getattr__(name):
    mod = _FRONT.get(name)
    if mod is not None:
        value = getattr(_import_module(f".{mod}", __name__), name)
        globals()[name] = value  # later lookups skip this function
        return value
    mod = _DEPRECATED.get(name)
    if mod is not None and _import_probe():  # from oddbands import name: the probe before the real lookup
        return getattr(_import_module(f".{mod}", __name__), name)
    if mod is not None:  # not cached: every top-level use warns
        _warnings.warn(f"oddbands.{name} is deprecated; use oddbands.{mod}.{name}", DeprecationWarning,
                       stacklevel=2)
        return getattr(_import_module(f".{mod}", __name__), name)
    if _is_submodule(name):
        return _import_module(f".{name}", __name__)  # the import binds it as an attribute
    raise AttributeError(f"module 'oddbands' has no attribute {name!r}")


def __dir__():
    return sorted([*__all__, "__version__"])


_sys.modules[__name__].__class__ = _Package

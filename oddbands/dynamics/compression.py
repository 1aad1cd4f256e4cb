r"""Uniaxial compression of an open sample (Fig. 2c): the Poisson ratio ν and the odd ratio ν^o.

Load through the top and bottom rows, relax (the exact static state, or the paper's RK2
protocol), fit the bulk strain, and compare with the Cauchy–Born continuum
(:func:`oddbands.continuum.poisson_ratios`).
"""
from __future__ import annotations

import json

import numpy as np
import xarray as xr

from ..geometry import finite_sample
from ..numeric import check_parameters
from ..spectra import stability
from ._common import LinearlyUnstable, attrs
from ._common import setup
from .stability import point_label, stability_of
from .statics import fit_strain, static_of, uniaxial_load
from .stepper import run

__all__ = ["uniaxial_compression"]


def _moduli(lattice, params):
    """Cauchy–Born B, μ, A, K^o of ``lattice`` at the (validated) constants ``params``, as floats."""
    from ..moduli import cauchy_born
    from ..symbolic import parameter_symbol

    mod = cauchy_born(lattice).moduli
    subs = {parameter_symbol(p): float(v) for p, v in check_parameters(lattice, params).items()}
    return {k: float(mod[k].subs(subs)) for k in ("B", "mu", "A", "Ko")}


def uniaxial_compression(lattice, cells, *, strain=0.01, stress=None, bulk=0.25, cell="rectangular",
                         relax="static", law="linear", dt=None, t_final=None, progress="auto",
                         check_sample=True, **params) -> xr.Dataset:
    r"""Poisson ratio ν and odd ratio ν^o of an open sample under uniaxial stress (Fig. 2c).

    An open ``cells`` sample with free sides is loaded through its top and bottom rows
    (:func:`uniaxial_load`) with :math:`\sigma_{yy} = p`, by default
    :math:`p = -\epsilon E` with :math:`E` the continuum Young modulus (the paper's
    "pressure εE"); the strain :math:`G_{mn} = \partial_m u_n` of the bulk is fitted
    (:func:`fit_strain`) and, with the symmetric strain :math:`u^s = (G + G^T)/2`,

    .. math:: \nu = -u^s_{xx}/u^s_{yy},\qquad \nu^o = -u^s_{yx}/u^s_{yy},\qquad E = p/u^s_{yy}

    (Methods Eqs. ``Pois``, ``Oddrat``, ``young``). Relaxation: ``"static"`` is the exact
    linear answer (:func:`static_response`: one sparse solve, rigid drift removed);
    ``"rk2"`` integrates :func:`run` (``law``, ``dt``, ``t_final``) from the paper's
    affine initial strain (:math:`u_{yy} = \epsilon`, :math:`u_{xx} = -\nu\epsilon`,
    :math:`u_{yx} = -\nu^o\epsilon` with continuum ν, ν^o, here with ε = p/E).

    The continuum prediction uses the exact Cauchy–Born moduli of ``lattice``
    (:func:`oddbands.continuum.poisson_ratios`, valid for A = 0).

    With ``check_sample`` the finite sample itself is checked too
    (:func:`oddbands.dynamics.linear_stability`): free edges can be unstable where the bulk is not (for
    the Fig. 2 honeycomb family the semi-infinite free zigzag edge is, from
    :math:`k^o_1 = 3.90264` (:func:`oddbands.edge_threshold`). The finite sample's own
    spectrum decides, not that threshold: a finite edge need not host the unstable
    q_par = π mode, so e.g. the 60 x 30 sample is still stable at 4.0).

    Raises
    ------
    LinearlyUnstable
        When :func:`oddbands.stability` finds the infinite lattice linearly unstable, or
        (``check_sample``) the open sample is: there is no reachable static state and no
        ratio; the message names the mode.
    """
    from ..continuum import poisson_ratios

    bulk_st = _bulk_stable(lattice, params)
    mod = _moduli(lattice, params)
    torque_free = abs(mod["A"]) <= 1e-12 * max(abs(mod["B"]), abs(mod["mu"]), 1e-300)
    pred = poisson_ratios(mod["B"], mod["mu"], mod["Ko"]) if torque_free else None
    if stress is None:
        if pred is None:
            raise ValueError("A ≠ 0: no continuum Young modulus to set the stress; give stress=")
        stress = -float(strain) * pred["E"]
    p = float(stress)
    sample = finite_sample(lattice, cells, periodic=False, cell=cell)
    f = uniaxial_load(sample, p)
    st = setup(sample, params, force=f)  # the one validation of the sample's constants
    values = st.values
    if check_sample:
        _sample_stable(st, cells, bulk_st)
    if relax == "static":
        if law != "linear":
            raise ValueError("relax='static' is the linear answer; use relax='rk2' for the nonlinear law")
        sr = static_of(st)
        u, drift = sr.u.values, float(sr.angular_velocity)
    elif relax == "rk2":
        u, drift = _paper_protocol(sample, f, p, pred, law=law, dt=dt, t_final=t_final, progress=progress,
                                   values=values), np.nan
    else:
        raise ValueError(f"unknown relax {relax!r}; choose 'static' or 'rk2'")
    return _ratios(sample, values, u, p, mod, pred, drift, bulk=bulk, relax=relax, law=law,
                   torque_free=torque_free)


def _bulk_stable(lattice, params):
    """The bulk's :func:`oddbands.stability`; LinearlyUnstable, naming the mode, unless it is stable."""
    st = stability(lattice, **params)
    if bool(st.stable):
        return st
    q = [float(st.qx), float(st.qy)]
    label = point_label(lattice, q)
    raise LinearlyUnstable(
        f"{lattice.name} at {json.dumps({p: float(v) for p, v in params.items()})} is linearly unstable: "
        f"min Re λ = {float(st.min_re):.4g} at q = ({q[0]:.6g}, {q[1]:.6g})"
        f"{' (the ' + label + ' point)' if label else ''}; "
        "no static state exists, so no Poisson or odd ratio", stability=st)


def _sample_stable(st, cells, bulk_st):
    """LinearlyUnstable unless the open sample itself (free edges included) is linearly stable."""
    sample = st.sample
    ls = stability_of(st, bulk=bulk_st)
    if not bool(ls.stable):
        raise LinearlyUnstable(
            f"the open {cells[0]} x {cells[1]} sample of {sample.lattice.name} is linearly unstable although the "
            f"infinite lattice is stable: a mode of its free edges grows. {ls.attrs['summary']} "
            "The static solution exists but is never reached; no Poisson or odd ratio", stability=ls)


def _paper_protocol(sample, f, p, pred, *, law, dt, t_final, progress, values):
    """Methods: RK2 from the continuum's affine strain (u_yy = ε, u_xx = -νε, u_yx = -ν^o ε), ε = p/E."""
    if pred is None:
        raise ValueError("the affine initial strain needs the continuum ratios (A = 0)")
    eps = p / pred["E"]
    G0 = np.array([[-pred["nu"] * eps, 0.0], [-pred["nu_odd"] * eps * 2, eps]])  # rows m, cols n
    # u^s_yx = (G_yx + G_xy)/2 with G_xy = 0 (the paper's u_xy = 0): G_yx = 2 u^s_yx
    r = sample.positions - sample.positions.mean(axis=0)
    out = run(sample, r @ G0, dt=dt, t_final=t_final, law=law, method="rk2", force=f,
              record_every=None, progress=progress, **values)
    return out.u.values[-1]


def _ratios(sample, values, u, p, mod, pred, drift, *, bulk, relax, law, torque_free):
    """The result: ν, ν^o, E from the fitted bulk strain, the moduli and the continuum prediction."""
    G = fit_strain(sample, u, bulk=bulk)
    Gs = 0.5 * (G.values + G.values.T)
    uxx, uyy, uyx = Gs[0, 0], Gs[1, 1], Gs[1, 0]
    data = {
        "nu": ((), -uxx / uyy, {"long_name": "Poisson ratio -u^s_xx/u^s_yy"}),
        "nu_odd": ((), -uyx / uyy, {"long_name": "odd ratio -u^s_yx/u^s_yy"}),
        "E": ((), p / uyy, {"long_name": "Young modulus p/u^s_yy"}),
        "gradient": G,
        "stress": ((), p),
    }
    if relax == "static":
        data["angular_velocity"] = ((), drift, {"long_name": "rigid drift (static relax only)"})
    for k, v in mod.items():
        data[k] = ((), v)
    if pred is not None:
        data["predicted_nu"] = ((), pred["nu"])
        data["predicted_nu_odd"] = ((), pred["nu_odd"])
        data["predicted_E"] = ((), pred["E"])
    return xr.Dataset(data, attrs=attrs(sample, values, relax=relax, law=law, bulk=bulk,
                                        torque_free=int(torque_free)))

"""The off-line part of the GLR scheme: :func:`fit_glr` -> :class:`GLRModel`.

From a fault-free training record: the nominal plant model (OE(2, 2, d + 1),
:func:`fdi_repro.ident.outputerror.fit_oe`, the plant residual's reference), the PI law
(:func:`fdi_repro.ident.parity.fit_controller`, the controller parity residual's), the Fisher
information of the nominal model (its own uncertainty, a nuisance of every hypothesis), and,
from the *approximate* loop the scheme is given, the calibrated physical model and one
:class:`~fdi_repro.schemes.glr.calibration.Family` of switched models per plant parameter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ...ident.outputerror import OEModel, fit_oe
from ...ident.parity import ControllerModel, fit_controller
from ...loop.record import SimRecord
from ...loop.simulation import LoopConfig
from .calibration import Family, calibrate, make_family, model_row, oe_fisher
from .config import GLRConfig

__all__ = ["GLRModel", "fit_glr"]


@dataclass(frozen=True, eq=False)
class GLRModel:
    """The fitted GLR scheme.

    Attributes
    ----------
    config : GLRConfig
    oe : OEModel
        Nominal plant model identified on the training record.
    controller : ControllerModel
        PI law identified on the training record.
    calibrated : LoopConfig
        The approximate loop calibrated to ``oe``.
    approx : LoopConfig
        The approximate loop the scheme was given.
    families : tuple of fdi_repro.schemes.glr.calibration.Family
        One per plant parameter of ``config.parameters``, in order.
    names : tuple of str
        ``config.parameters``: the names of the codes ``+-(j + 1)``.
    Ts : float
        Sampling period [s].
    delay : int
        Loop delay [samples].
    nominal_tab : ndarray, shape (8,)
        ZOH row of the calibrated nominal model.
    fisher : ndarray, shape (4, 4)
        Information of the nominal OE coefficients on the training record, per ``sigma^2``.
    """

    config: GLRConfig
    oe: OEModel
    controller: ControllerModel
    calibrated: LoopConfig
    approx: LoopConfig
    families: tuple[Family, ...]
    names: tuple[str, ...]
    Ts: float
    delay: int
    nominal_tab: NDArray[np.float64]
    fisher: NDArray[np.float64]

    @property
    def ctrl_params(self) -> tuple[str, ...]:
        """The controller-channel parameters of the configuration."""
        return self.config.controller_parameters


def fit_glr(training: SimRecord, loop: LoopConfig, config: GLRConfig | None = None) -> GLRModel:
    """Fit the GLR scheme.

    Parameters
    ----------
    training : SimRecord
        Fault-free training record(s) of the true loop.
    loop : LoopConfig
        The approximate loop the hypotheses are built on (its motor parameters may be off: they
        are calibrated to the nominal model identified on ``training``).  Its faults are ignored.
    config : GLRConfig, optional

    Returns
    -------
    GLRModel

    Raises
    ------
    ValueError
        A faulty ``training`` record, a ``loop``/``training`` of the wrong type or sampling
        period, a configured parameter the loop does not have, or a plant that is not 2-state.
    """
    config = GLRConfig() if config is None else config
    if not isinstance(config, GLRConfig):
        raise ValueError(f"config must be a GLRConfig, got {type(config).__name__}")
    if not isinstance(training, SimRecord):
        raise ValueError(f"training must be a SimRecord, got {type(training).__name__}")
    if not isinstance(loop, LoopConfig):
        raise ValueError(f"loop must be a LoopConfig, got {type(loop).__name__}")
    if any(c.faults for c in training.configs):
        raise ValueError("training must be fault-free")
    if abs(training.Ts - loop.Ts) > 1e-12 * loop.Ts:
        raise ValueError(f"loop.Ts ({loop.Ts:g} s) must be the training's ({training.Ts:g} s)")
    known = tuple(loop.fault_parameters)
    for p in config.plant_parameters:
        if p not in known:
            raise ValueError(
                f"config.parameters: {p!r} is not a parameter of the loop; choose from {known}"
            )
    if loop.motor.state_space()[0].shape != (2, 2):
        raise ValueError("loop: the GLR scheme's kernels need a 2-state plant")
    oe = fit_oe(training.y, training.u)
    c = loop.controller
    ctrl = fit_controller(training.r, training.y, training.u, c.u_min, c.u_max)
    cal = calibrate(loop.nominal(), oe, training, config.prior_sd)
    fisher = oe_fisher(oe, training.u, training.y[:, 0]) * oe.sigma**2 / oe.sigma**2
    theta = np.array(oe.theta)
    fams = tuple(
        make_family(cal, p, theta, training.u[0], config.n_uncertain, config.uncertain_step)
        for p in config.plant_parameters
    )
    return GLRModel(
        config=config,
        oe=oe,
        controller=ctrl,
        calibrated=cal.loop,
        approx=loop,
        families=fams,
        names=tuple(config.parameters),
        Ts=training.Ts,
        delay=loop.delay,
        nominal_tab=model_row(cal.loop),
        fisher=fisher,
    )

"""The continuation problem: the model, its free parameter (a parameter path) and the drive parameter's value
while another parameter is free."""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
import numpy.typing as npt

from .. import equilibria as eq
from ..errors import ParameterError
from ..integrate import check_model
from ..physics import Chain


@dataclass(frozen=True)
class Problem:
    """Model, free parameter and the drive parameter's value while another parameter is free.

    ``param`` is a parameter path of the chain (``drive.omega_ref``, ``node[1].friction.T_s``,
    ``absorber[0].k_nl``, ...) or its preset's name for it (the rig's ``k_nl``, ``u``); None, or ``u`` on any
    chain, is the drive parameter (:attr:`Chain.drive_path`). ``drive_value`` is the drive parameter's value
    while another one is free (None: the chain's own)."""

    model: Chain
    param: str | None = None
    drive_value: float | None = None

    def __post_init__(self) -> None:
        model = check_model(self.model)
        param = model.drive_path if self.param is None else self.param.replace(" ", "")
        if param == "u" or model.names.paths(param) == (model.drive_path,):
            param = model.drive_path
        object.__setattr__(self, "param", param)
        model.parameter(param)  # a ParameterError names a bad path
        if self.drive_value is None:
            object.__setattr__(self, "drive_value", model.drive_value)

    @property
    def path(self) -> str:
        """The free parameter's path (``param`` once the problem is built)."""
        return cast(str, self.param)

    @property
    def is_drive(self) -> bool:
        """Whether the free parameter is the drive parameter (the rig's voltage u)."""
        return self.param == self.model.drive_path

    @property
    def bit(self) -> int:
        """State index of the bit's speed (omega_l on the paper's rig): the Poincare section's coordinate."""
        return self.model.bit_speed_index

    @property
    def bit_contact(self) -> int | None:
        """Index of the bit's friction contact (1 on the paper's rig), None if the bit has none."""
        chain = self.model
        return len(chain.contact_nodes) - 1 if chain.nodes[-1].contact is not None else None

    @property
    def slip_modes(self) -> npt.NDArray[np.int64]:
        """Every contact slipping forward."""
        return np.ones(len(self.model.contact_nodes), dtype=np.int64)

    def at(self, parameter_value: float) -> tuple[Chain, float]:
        """The model with the free parameter at ``parameter_value``, and the drive parameter's value there."""
        if self.is_drive:
            return self.model, float(parameter_value)
        # drive_value: a float once __post_init__ has run
        return self.model.with_parameter(self.path, float(parameter_value)), cast(float, self.drive_value)

    def section_level(self, parameter_value: float) -> float:
        """The Poincare section's level: the bit's speed at the slipping equilibrium."""
        model, drive_value = self.at(parameter_value)
        w = eq.slipping_equilibrium_speed(model, drive_value)
        if w is None:
            raise ParameterError(f"no slipping equilibrium at {self.param} = {parameter_value}: no Poincare section")
        return w

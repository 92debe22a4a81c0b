"""Adaptive cruise control (Ames, Grizzle, Tabuada, CDC 2014), with the published parameters.

State ``x = (v, z)``: ego speed v (m/s) and gap z to the lead car (m); input u: wheel force (N).

    v' = (u - F_r(v)) / m,   z' = v_lead - v,   F_r(v) = f0 + f1 v + f2 v^2

Safety is a time headway of 1.8 s: ``h(x) = z - 1.8 v >= 0`` (relative degree 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from verifiers.cbf.barriers import ControlBarrierFunction
from verifiers.cbf.class_k import ClassK
from verifiers.cbf.dynamics import ControlAffineSystem


@dataclass(frozen=True)
class ACCParameters:
    """Published ACC parameters (SI units)."""

    mass: float = 1650.0  # kg
    f0: float = 0.1  # N
    f1: float = 5.0  # N s / m
    f2: float = 0.25  # N s^2 / m^2
    lead_speed: float = 13.89  # m/s
    desired_speed: float = 24.0  # m/s
    gravity: float = 9.81  # m/s^2
    force_fraction: float = 0.3  # |u| <= 0.3 m g
    time_headway: float = 1.8  # s

    @property
    def force_bound(self) -> float:
        """The wheel-force bound ``0.3 m g`` (N)."""
        return self.force_fraction * self.mass * self.gravity

    def rolling_resistance(self, v: float | np.ndarray) -> float | np.ndarray:
        """``F_r(v) = f0 + f1 v + f2 v^2`` (N)."""
        return self.f0 + self.f1 * v + self.f2 * v * v


def acc_system(params: ACCParameters = ACCParameters()) -> ControlAffineSystem:
    """The ACC dynamics as a symbolic control-affine system."""
    x = ca.SX.sym("x", 2)
    v = x[0]
    f = ca.vertcat(-params.rolling_resistance(v) / params.mass, params.lead_speed - v)
    g = ca.vertcat(1.0 / params.mass, 0.0)
    return ControlAffineSystem.from_casadi(
        x, f, g, name="acc", state_names=("v", "z"), input_names=("force",)
    )


def acc_barrier(
    system: ControlAffineSystem,
    params: ACCParameters = ACCParameters(),
    class_k: ClassK | float = 1.0,
) -> ControlBarrierFunction:
    """``h = z - 1.8 v`` (m): the time-headway barrier."""
    return ControlBarrierFunction(
        system, lambda x: x[1] - params.time_headway * x[0], class_k, name="headway"
    )

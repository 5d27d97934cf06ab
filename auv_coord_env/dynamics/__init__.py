"""Vehicle parameters and the vertical-plane plant (pure numpy; numba only in ``kernel``).

State indices: ``U, W, Q, X, Z, THETA`` (:data:`STATE_NAMES`, :mod:`.plant`).
"""

from .integrate import actuate, rk4_step, step
from .plant import (
    STATE_NAMES,
    THETA,
    PlantCoefficients,
    Q,
    U,
    W,
    X,
    Z,
    coefficients,
    depth_rate,
    dynamics,
    level_flight_state,
)
from .vehicle import (
    PAPER_AUV,
    REMUS100,
    TABLE1,
    VEHICLE_PRESETS,
    PitchModel,
    TorpedoCoefficients,
    Vehicle,
    get_vehicle,
)

__all__ = [
    "PAPER_AUV",
    "REMUS100",
    "STATE_NAMES",
    "TABLE1",
    "THETA",
    "VEHICLE_PRESETS",
    "PitchModel",
    "PlantCoefficients",
    "Q",
    "TorpedoCoefficients",
    "U",
    "Vehicle",
    "W",
    "X",
    "Z",
    "actuate",
    "coefficients",
    "depth_rate",
    "dynamics",
    "get_vehicle",
    "level_flight_state",
    "rk4_step",
    "step",
]

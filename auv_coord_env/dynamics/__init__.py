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
    "STATE_NAMES", "U", "W", "Q", "X", "Z", "THETA",
    "PlantCoefficients", "coefficients", "depth_rate", "dynamics", "level_flight_state",
    "rk4_step", "actuate", "step",
    "Vehicle", "PitchModel", "TorpedoCoefficients", "TABLE1", "PAPER_AUV", "REMUS100",
    "VEHICLE_PRESETS", "get_vehicle",
]

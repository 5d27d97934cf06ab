"""Vehicle parameters and the vertical-plane plant (pure numpy)."""

from .integrate import actuate, rk4_step, step
from .plant import (
    STATE_NAMES,
    THETA,
    PlantCoefficients,
    coefficients,
    dynamics,
    level_flight_state,
)
from .plant import Q as Q_IDX
from .plant import U as U_IDX
from .plant import W as W_IDX
from .plant import X as X_IDX
from .plant import Z as Z_IDX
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
    "STATE_NAMES", "U_IDX", "W_IDX", "Q_IDX", "X_IDX", "Z_IDX", "THETA",
    "PlantCoefficients", "coefficients", "dynamics", "level_flight_state",
    "rk4_step", "actuate", "step",
    "Vehicle", "PitchModel", "TorpedoCoefficients", "TABLE1", "PAPER_AUV", "REMUS100",
    "VEHICLE_PRESETS", "get_vehicle",
]

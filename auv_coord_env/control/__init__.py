"""Scripted controllers (pure numpy): the paper's SMC and adaptive SMC."""

from .smc import (
    MESSAGE_DIM,
    MESSAGE_SCALE,
    AdaptationGains,
    AdaptiveSlidingModeController,
    ControlTerms,
    DepthLoopGains,
    OwnMeasurements,
    SlidingModeController,
    SMCGains,
    decode_message,
    encode_message,
    paper_adaptation_signal,
)

__all__ = [
    "MESSAGE_DIM",
    "MESSAGE_SCALE",
    "AdaptationGains",
    "AdaptiveSlidingModeController",
    "ControlTerms",
    "DepthLoopGains",
    "OwnMeasurements",
    "SMCGains",
    "SlidingModeController",
    "decode_message",
    "encode_message",
    "paper_adaptation_signal",
]

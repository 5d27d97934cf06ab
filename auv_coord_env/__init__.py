"""auv-coord-env."""

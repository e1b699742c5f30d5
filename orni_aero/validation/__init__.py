"""Validation: the model against measurement and a higher-fidelity method."""

"""Design tools over the model: the kinematic optimizer, trims and the power
curve, parametric sweeps and their plots."""

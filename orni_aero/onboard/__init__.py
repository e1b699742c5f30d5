"""Onboard estimation: the flap tracker, the estimator that runs the model at
each flap sample, its diagnostics and the strip geometry shown in RViz. No
ROS here: the nodes are adapters over it."""

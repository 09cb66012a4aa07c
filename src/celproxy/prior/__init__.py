"""Steps that use the motion prior: time warping, the pose descriptor, the view, registration."""

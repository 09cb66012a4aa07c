"""Estimating the artist's camera from the drawing and the motion prior (paper §3.3)."""

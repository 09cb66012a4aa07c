"""The numeric core: skeletons, motions, markers, drawings and cameras as arrays. No file access."""

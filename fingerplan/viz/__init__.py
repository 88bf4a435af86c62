"""Visualisation: meshcat playback (planners never import this package)."""

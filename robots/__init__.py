"""Robot description files shipped with fingerplan (installed as ``fingerplan.robots``)."""

"""The robot-free core: fields, brackets, P. Hall basis, flows and smooth planning."""

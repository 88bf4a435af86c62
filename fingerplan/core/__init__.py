"""The robot-free core: fields, brackets, P. Hall basis, flows, smooth and stratified planning."""

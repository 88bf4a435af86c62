"""The model layer: the hand (Pinocchio), object surfaces, and contact geometry (coal)."""

"""Independent closed-form reference model of the planar snake robot (no Pinocchio)."""

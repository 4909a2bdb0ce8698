"""Arm models, batched forward kinematics, Jacobians and inverse kinematics (step 1-3 of Fig. 4)."""

"""The arm: robots as data, the Pinocchio model and its compiled twin, the plant, trajectories, URDF out."""

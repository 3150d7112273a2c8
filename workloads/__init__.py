"""What is simulated, as data: robots, trajectories, architectures, experiments (TOML, SI units)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parent

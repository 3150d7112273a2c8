"""The edge: tables and plots of results (the only layer that imports matplotlib)."""

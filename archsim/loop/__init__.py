"""The closed loop: its parameters, the Timing it takes, the compiled kernel, identifier and controller plug-ins, metrics."""

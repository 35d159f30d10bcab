"""The device: its constants, gas dynamics, model, solver, closed-form bounds and compile cache."""

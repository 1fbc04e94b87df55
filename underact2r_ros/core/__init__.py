"""The core: the model (the one source of the equations), the exact plant, sensors, outcomes."""

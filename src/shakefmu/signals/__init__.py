"""Ground-motion records and test signals (numpy/scipy only, bundled into the GroundMotion FMU)."""

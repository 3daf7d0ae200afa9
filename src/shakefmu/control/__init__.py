"""Plain discrete-time controllers and the LTI blocks they share (numpy/scipy only, bundled)."""

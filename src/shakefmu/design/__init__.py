"""Design-time tools (python-control, scipy): analytic models, coupling analysis, controller design.

Not bundled into FMUs.
"""

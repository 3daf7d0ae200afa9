"""Plain numerical models of the shake-table plant (no FMI).

Everything in this package depends only on numpy and scipy, uses relative imports and is bundled
into the FMUs.
"""

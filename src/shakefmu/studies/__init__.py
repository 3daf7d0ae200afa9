"""The studies the two papers make, run on the shipped systems: identification of the table
(:mod:`.identify`), the uniaxial controller comparison of Nakata 2010 Table 1 (:mod:`.uniaxial`),
the 6-DOF earthquakes (:mod:`.sixdof_earthquakes`) and FRF matrix (:mod:`.sixdof_frf`), and the
plain loops that run the same models without a master (:mod:`.direct`)."""

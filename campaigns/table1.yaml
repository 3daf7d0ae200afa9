# Nakata 2010 Table 1 on the co-simulated table: every shipped record under ATTC and under DFCS.
# shakefmu sweep campaigns/table1.yaml [--workers 2] [--scheduler ADDRESS]
name: table1
systems: [uniaxial_attc, uniaxial_dfcs]
records: all

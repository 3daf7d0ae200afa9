# The Table-1 campaign cut to the first 20 s of each record (the scaling benchmark of the README).
name: table1_20s
systems: [uniaxial_attc, uniaxial_dfcs]
records: all
stop_time: 20

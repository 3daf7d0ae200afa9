# How far can the table drift from the identified model before ATTC loses to DFCS? The shipped
# payload table (250 kg, 3 Hz, 2 % specimen) under the ATTC and the DFCS designed for it, both kept,
# while the plant drifts: oil bulk modulus 0.5-0.9 GPa (nominal 0.7) against the specimen's mass
# 150-350 kg (nominal 250; with its stiffness kept the frequency goes 3.9-2.5 Hz), and the valve
# flow gain -20 % to +20 % (Q_rated) in the second grid below. Report: report_drift.png, report.md.
name: attc_drift
systems: [uniaxial_attc_payload, uniaxial_dfcs_payload]
records: [kobe_1995_RSN1106_KJM000, northridge_1994_RSN1084_SCS052]
stop_time: 20
params: {platform.seed: 1}
grid:
  actuator.beta: [0.5e9, 0.6e9, 0.7e9, 0.8e9, 0.9e9]
  specimen.m[1]: [150, 200, 250, 300, 350]

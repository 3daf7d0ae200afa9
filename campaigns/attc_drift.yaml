# How far can the table drift from the identified model before ATTC loses to DFCS? The shipped
# payload table (250 kg, 3 Hz, 2 % specimen) under the ATTC and the DFCS designed for it, both kept,
# while the plant drifts: oil bulk modulus 0.5-0.9 GPa (nominal 0.7) against the specimen's mass
# 150-350 kg (nominal 250; with its stiffness kept the frequency goes 3.9-2.5 Hz). The valve-gain
# axis is campaigns/attc_drift_valve.yaml. Report: report_drift.png, report.md (README, Campaigns).
name: attc_drift
systems: [uniaxial_attc_payload, uniaxial_dfcs_payload]
records: [kobe_1995_RSN1106_KJM000, northridge_1994_RSN1084_SCS052]
stop_time: 20
params: {platform.seed: 1}
grid:
  actuator.beta: [0.5e9, 0.6e9, 0.7e9, 0.8e9, 0.9e9]
  specimen.m[1]: [150, 200, 225, 250, 275, 300, 350]

# The valve-gain axis of campaigns/attc_drift.yaml: the rated flow (and so the valve's flow gain)
# 20 % below to 20 % above the identified table's (38 L/min), both designs kept.
name: attc_drift_valve
systems: [uniaxial_attc_payload, uniaxial_dfcs_payload]
records: [kobe_1995_RSN1106_KJM000, northridge_1994_RSN1084_SCS052]
stop_time: 20
params: {platform.seed: 1}
grid:
  actuator.Q_rated: [5.0667e-4, 5.7e-4, 6.3333e-4, 6.9667e-4, 7.6e-4]

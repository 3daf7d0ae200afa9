# The valve-gain axis of campaigns/attc_drift.yaml: the rated flow (and so the valve's flow gain)
# from 10 % below to 10 % above the identified table's (38 L/min = 6.3333e-4 m3/s), both designs
# kept. ATTC's feed-forward inverts the identified gain; DFCS's displacement loop corrects it.
name: attc_drift_valve
systems: [uniaxial_attc_payload, uniaxial_dfcs_payload]
records: [kobe_1995_RSN1106_KJM000, northridge_1994_RSN1084_SCS052]
stop_time: 20
params: {platform.seed: 1}
grid:
  actuator.Q_rated: [5.7e-4, 6.0167e-4, 6.1433e-4, 6.27e-4, 6.3333e-4, 6.3967e-4, 6.5233e-4, 6.65e-4, 6.9667e-4]

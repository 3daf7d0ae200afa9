# ADC robustness to model errors (the ADC paper's open question), with TVC under the same errors.
# The designs stay nominal (the ctrl parameters of the shipped systems); the plant FMUs get the
# errors: bulk modulus +-20 % (one oil, all actuators), valve flow gain +-20 % per valve, payload
# mass +-50 % and its centre of gravity shifted by up to 0.1 m on each axis. Nominal values: beta
# 0.7 GPa, Q_rated 30 L/min = 5e-4 m3/s, m_load 145 kg, c_load (-0.1, 0, 0.32) m.
# Each task: Kobe 1995 (KJM000 in X, KJM090 in Y, 2/3 KJM000 in Z) for 15 s, and the 6x6 FRF
# matrix from 24 s of simultaneous random excitation of all six DOFs; the linear model of the same
# perturbed plant gives the coupling expected from the model errors alone.
name: adc_robustness
systems: [sixdof_adc, sixdof_tvc]
records: [kobe_1995_RSN1106_KJM000]
stop_time: 15
frf: {duration: 24, band: [1, 100], amplitude: 1.0, rot_amplitude: 1.0, segment: 2.0}
nominal: true
montecarlo:
  samples: 16
  seed: 2026
  uniform:
    act*.beta: [0.56e9, 0.84e9]
    act1.Q_rated: [4.0e-4, 6.0e-4]
    act2.Q_rated: [4.0e-4, 6.0e-4]
    act3.Q_rated: [4.0e-4, 6.0e-4]
    act4.Q_rated: [4.0e-4, 6.0e-4]
    act5.Q_rated: [4.0e-4, 6.0e-4]
    act6.Q_rated: [4.0e-4, 6.0e-4]
    act7.Q_rated: [4.0e-4, 6.0e-4]
    act8.Q_rated: [4.0e-4, 6.0e-4]
    platform.m_load: [72.5, 217.5]
    platform.c_load[1]: [-0.2, 0.0]
    platform.c_load[2]: [-0.1, 0.1]
    platform.c_load[3]: [0.22, 0.42]

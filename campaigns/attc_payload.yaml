# ATTC with specimens (Nakata's open question): a one-storey specimen of 0-500 kg with a fixed-base
# frequency of 1-10 Hz (2 % damping) on the uniaxial table, under the ATTC designed for the bare
# table, and under an ATTC designed anew after identifying the table with the specimen on it
# (the shipped identification procedure: 480 s of band-limited valve excitation at 0.08 V RMS, with
# ATTC's load-pressure compensation in the identifying loop).
name: attc_payload
systems: [uniaxial_attc]
records: [kobe_1995_RSN1106_KJM000]
stop_time: 20
specimen:
  mass: [0, 100, 250, 400, 500]
  freq: [1, 2, 3, 5, 7, 10]
  zeta: 0.02
  reidentify: [false, true]

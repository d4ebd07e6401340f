# Correspondence: the bundled arm scene (config/arm.yaml) -> OpenSim's arm26 model, for
# comparing their muscle paths (python -m muscle_ros.bench.osim_compare arm26.osim
# --scene config/arm.yaml --correspondence config/maps/arm26_opensim.yaml).
# muscles: scene muscle -> OpenSim muscle; coordinates: OpenSim coordinate -> scene joint.
# The scene's other joints stay at zero (arm26 has no shoulder abduction, rotation or
# pronation; zero pronation is arm26's supinated forearm).
muscles:
  biceps_long: BIClong
  biceps_short: BICshort
  brachialis: BRA
  triceps_long: TRIlong
  triceps_lateral: TRIlat
coordinates:
  r_elbow_flex: elbow_flexion
  r_shoulder_elev: shoulder_flexion

# Zhu et al. 2014: semi-elliptic obstacle stretched along x by xi = 2/3; the outlet displacements
# barely change from outlet_dy.sweep.yaml (xi = 2 slightly better).
base: stiff_Ca0.05_h0.015.yaml
set:
  scene.obstacle.stretch: 0.6666666666666666
vary:
  capsule.Ca: [0.05, 0.1, 0.15, 0.2, 0.25, 0.3]
  capsule.h_ini: [0.15, 0.3]

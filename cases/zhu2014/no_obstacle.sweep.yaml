# Zhu et al. 2014: without the obstacle the trajectories of stiff and floppy capsules barely
# differ (compare the matching points of outlet_dy.sweep.yaml).
base: stiff_Ca0.05_h0.015.yaml
set:
  scene.obstacle.shape: none
vary:
  capsule.Ca: [0.05, 0.3]
  capsule.h_ini: [0.15, 0.3]

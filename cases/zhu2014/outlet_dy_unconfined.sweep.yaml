# Zhu et al. 2014, "unconfined" variant: periodic in z (period 4) instead of walls, same mean
# velocity: smaller outlet displacements than outlet_dy.sweep.yaml, point by point.
base: stiff_Ca0.05_h0.015.yaml
set:
  scene.z_periodic: true
  # the near-wall images are not yet summed over the period (README, Known limitations)
  numerics.wall_images: false
vary:
  capsule.Ca: [0.05, 0.1, 0.15, 0.2, 0.25, 0.3]
  capsule.h_ini: [0.15, 0.3]

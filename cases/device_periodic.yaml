# The sorting device of Zhu, Rorai, Mitra & Brandt (Soft Matter 2014): duct 8 x 4,
# semicircular obstacle of radius 2 at the junction, 45-degree diffuser.
# Variant "unconfined": periodic in z with period 4 instead of walls, same mean velocity.
scene:
  kind: device
  duct_width: 8.0
  duct_height: 4.0
  z_periodic: true
  inlet_length: 12.0
  obstacle: {shape: semicircle, radius: 2.0, stretch: 1.0}
  diffuser: {angle_deg: 45.0, length: 12.0}
  mesh: {refine_halfwidth: 2.5}  # element sizes from numerics.preset
capsule:
  Ca: 0.05
  Cb: 0.01
  law: neo_hookean
  shape: sphere
  h_ini: 0.015
numerics:
  preset: standard  # degree 16, mesh 1.6/0.5 (README "Accuracy presets")
  t_end: 60.0
  # the near-wall images are not yet summed over the period (README, Known limitations):
  # the plain split with the last-resort barrier
  wall_images: false

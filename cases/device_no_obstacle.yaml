# The sorting device of Zhu, Rorai, Mitra & Brandt (Soft Matter 2014): duct 8 x 4,
# semicircular obstacle of radius 2 at the junction, 45-degree diffuser.
# Variant: no obstacle.
scene:
  kind: device
  duct_width: 8.0
  duct_height: 4.0
  z_periodic: false
  inlet_length: 12.0
  obstacle: {shape: none}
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

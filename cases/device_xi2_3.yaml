# The sorting device of Zhu, Rorai, Mitra & Brandt (Soft Matter 2014): duct 8 x 4,
# semicircular obstacle of radius 2 at the junction, 45-degree diffuser.
# Variant: semi-elliptic obstacle stretched along x by xi = 2/3.
scene:
  kind: device
  duct_width: 8.0
  duct_height: 4.0
  z_periodic: false
  inlet_length: 12.0
  obstacle: {shape: semicircle, radius: 2.0, stretch: 0.6666666666666666}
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

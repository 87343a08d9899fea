# Straight rectangular duct 8 x 4 (validation of the FE Stokes solver and of the
# capsule in a duct).
scene:
  kind: duct
  duct_width: 8.0
  duct_height: 4.0
  duct_length: 16.0
  mesh: {h_max: 0.6, h_min: 0.3}  # finer than numerics.preset's 1.6/0.5: a validation case
capsule:
  Ca: 0.05
  Cb: 0.01
  h_ini: 0.0
numerics:
  degree: 12
  t_end: 10.0

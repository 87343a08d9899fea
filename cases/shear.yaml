# A neo-Hookean capsule in unbounded simple shear u = (y, 0, 0) (no mesh).
# Ca = mu * shear_rate * a / Gs (the paper's Gs convention, DESIGN section 2).
scene:
  kind: shear
  shear_rate: 1.0
capsule:
  Ca: 0.15
  Cb: 0.0
  law: neo_hookean
  shape: sphere
numerics:
  preset: standard  # degree 10 (README "Accuracy presets")
  t_end: 12.0
output:
  snapshot_every: 1.0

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
  # stop once D changes < 2e-4 over a shear time: t = 4.1, D within 0.01 % of the
  # converged value in ~3 s (README "Accuracy presets"); null runs to t_end
  steady_tol: 2.0e-4
output:
  snapshot_every: 1.0

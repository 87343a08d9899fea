# A design study the paper did not make (issue #14 item 3): how the obstacle's radius and the
# diffuser's angle change the separation of the paper's pair (Ca 0.05 vs 0.3) and of a
# stiffness ratio of 1.5 (Ca 0.1 vs 0.15).  Released at h_ini = 0.3, where every Ca of the
# pair reaches the outlet on the paper's device (docs/separability.md); draft preset (error
# bound 3.7 % in outlet_dy, README "Accuracy presets").  36 points, one mesh per geometry;
# results and wall time in docs/design.md (`capsort report` on the sweep directory).
# Radius 2.5 leaves gaps of 1.5 beside the obstacle in the duct of half-width 4: narrower
# than a capsule's diameter.
base: stiff_Ca0.05_h0.015.yaml
set:
  numerics.preset: draft
  numerics.t_end: 40.0
  capsule.h_ini: 0.3
  output.vtk: false
vary:
  scene.obstacle.radius: [1.5, 2.0, 2.5]
  scene.diffuser.angle_deg: [30.0, 45.0, 60.0]
  capsule.Ca: [0.05, 0.1, 0.15, 0.3]

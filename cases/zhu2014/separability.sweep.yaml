# Which pairs does the paper's device separate? (issue #14 item 2)  Outlet displacement over
# capillary number x release offset; capsort.study.separability turns the table into the
# release spreads over which two kinds of capsule exit apart, and the smallest Ca ratio the
# device sorts (`capsort report` / `capsort plot` on the sweep directory).  At the draft
# preset (error bound 3.7 % in outlet_dy, README "Accuracy presets"): 18 points, ~40 min (with
# Ca 0.2 at degree 12, draft's until 2026-12-25; more at its 14 now) on
# the embedded 2-worker cluster of a 2-core machine.  Ca = 0.3 is left out: released within
# 0.05 of the mid-plane it does not reach the outlet (docs/reproduction.md), and at draft its
# degree is 16, which would double the sweep's time; add it to `capsule.Ca` for the full range.
base: stiff_Ca0.05_h0.015.yaml
set:
  numerics.preset: draft
  numerics.t_end: 40.0
  output.vtk: false
vary:
  capsule.Ca: [0.05, 0.1, 0.2]
  capsule.h_ini: [0.015, 0.05, 0.15, 0.3, 0.4, 0.5]

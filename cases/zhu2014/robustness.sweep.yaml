# Issue #12 item 5: no numerical failure where the physics is benign.  Every capillary number
# of the paper's range against every release offset, at the draft preset (mesh 1.6/0.5, the
# base resolution; the degree raised to what the capsule needs to get round the obstacle,
# capsort.presets.DEGREE_FOR_CA: 10 up to Ca 0.1, 14 to 0.2, 16 beyond), the case's own
# defaults otherwise (wall images, the last-resort barrier, no volume correction).  Each
# point ends at the outlet or with its stop reason; `capsort report` tabulates them with
# their wall time.  docs/reproduction.md, "Robustness at the base resolution".
base: stiff_Ca0.05_h0.015.yaml
set:
  numerics.preset: draft
vary:
  capsule.Ca: [0.3, 0.2, 0.1, 0.05]  # the hard cases first
  capsule.h_ini: [0.015, 0.05, 0.15, 0.3]

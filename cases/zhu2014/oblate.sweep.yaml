# Zhu et al. 2014: an oblate capsule (axis ratio 1/1.2, short axis along y, same volume as the
# unit sphere) changes the stiff-floppy separation by about 0.5 % (compare with
# stiff_Ca0.05_h0.015.yaml and floppy_Ca0.3_h0.015.yaml).
base: stiff_Ca0.05_h0.015.yaml
set:
  capsule.shape: oblate
  capsule.aspect_ratio: 0.8333333333333334
  capsule.axis: [0.0, 1.0, 0.0]
vary:
  capsule.Ca: [0.05, 0.3]

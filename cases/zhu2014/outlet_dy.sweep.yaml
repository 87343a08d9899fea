# Zhu et al. 2014: outlet displacement dy(Ca) for h_ini = 0.15 and 0.3, and the overlap of the
# exit regions (unit circles around the centres) between any two points.
base: stiff_Ca0.05_h0.015.yaml
vary:
  capsule.Ca: [0.05, 0.1, 0.15, 0.2, 0.25, 0.3]
  capsule.h_ini: [0.15, 0.3]

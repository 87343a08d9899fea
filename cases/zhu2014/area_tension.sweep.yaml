# Zhu et al. 2014: area change, tension and energy along the trajectory for Ca = 0.05, 0.2, 0.3
# (h_ini = 0.015): (A/A0 - 1)/Ca collapses; tau_max/Gs peaks in the gap, about 3.5 at Ca = 0.3;
# E_max at the three stages 0.04, 0.1, 0.004 (Ca = 0.05) and 0.47, 3, 0.07 (Ca = 0.3).
base: stiff_Ca0.05_h0.015.yaml
vary:
  capsule.Ca: [0.05, 0.2, 0.3]

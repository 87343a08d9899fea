description: >
  The paper's variants (claims 7-10 of docs/reproduction.md) at the resolution of
  outlet_dy_coarse.sweep.yaml (shortened device, mesh 2.0/0.6, degree 10, station x = 4), so
  each point compares with the matching point of that sweep: no obstacle, the obstacle
  stretched by xi = 2 and 2/3, unconfined (periodic in z) and the oblate capsule (1/1.2,
  short axis along y), for the stiff and the floppy capsule released at h_ini = 0.3, and the
  baseline device again.
base: stiff_Ca0.05_h0.015.yaml
set:
  scene.diffuser.length: 8.0
  scene.mesh.h_max: 2.0
  scene.mesh.h_min: 0.6
  numerics.degree: 10
  numerics.t_end: 30.0
  output.vtk: false
  capsule.h_ini: 0.3
  capsule.axis: [0.0, 1.0, 0.0]
zip:
  # the stiff capsule with RKC2 (same outlet_dy as BS23 to 5e-4 at half the cost,
  # benchmarks/results/time_schemes.md), the floppy one with BS23 (cheaper there)
  - capsule.Ca: [0.05, 0.3]
    numerics.time_scheme: [rkc2, bs23]
  # The variants.  The first is the baseline (the paper's device, a sphere): the coarse
  # sweep's points again, run by the same code as the others so that small effects compare.
  # xi = 2 reaches x = -4, one radius from the default release point (x = -5), so it gets a
  # longer inlet (10) and is released at x = -7: 3 from the apex and from the inlet, as the
  # baseline is.
  - scene.obstacle.shape: [semicircle, none, semicircle, semicircle, semicircle, semicircle]
    scene.obstacle.stretch: [1.0, 1.0, 2.0, 0.6666666666666666, 1.0, 1.0]
    scene.inlet_length: [8.0, 8.0, 10.0, 8.0, 8.0, 8.0]
    capsule.x_ini: [null, null, -7.0, null, null, null]
    scene.z_periodic: [false, false, false, false, true, false]
    # (run before the near-wall images; they are not yet summed over the period)
    numerics.wall_images: [true, true, true, true, false, true]
    capsule.shape: [sphere, sphere, sphere, sphere, sphere, oblate]
name: "{scene.obstacle.shape}_xi{stretch:.3g}_zper{z_periodic}_{capsule.shape}_Ca{Ca:g}"

description: >
  The paper's variants (claims 7-10 of docs/reproduction.md) at the standard preset on the
  full device (station x = 8): no obstacle, the obstacle stretched by xi = 2 and 2/3,
  unconfined (periodic in z) and the oblate capsule (1/1.2, short axis along y), for the
  stiff and the floppy capsule released at h_ini = 0.3, and the baseline device again.
  variants_coarse.sweep.yaml is the same sweep on the shortened coarse device.
base: stiff_Ca0.05_h0.015.yaml
set:
  output.vtk: false
  capsule.h_ini: 0.3
  # Every capsule's grid pole along y, the oblate one's short axis: the grid's orientation
  # moves outlet_dy by up to 1 % at this preset (docs/reproduction.md, "Every wall DOF from
  # the 2p grid"), as much as the effects compared, so all points share it: the spheres
  # are oblate spheroids of aspect ratio 1 (a unit sphere whose grid turns with the axis).
  capsule.shape: oblate
  capsule.axis: [0.0, 1.0, 0.0]
zip:
  - capsule.Ca: [0.05, 0.3]
  # The first variant is the baseline (the paper's device, a sphere), run by the same code
  # and grid orientation as the others so that small effects compare.  All are released at
  # the default point (x = -9, 3 from the inlet; 5 before the apex of xi = 2).  The
  # unconfined one has no near-wall images: they are not yet summed over the period
  # (README, Known limitations), so it is the plain split with the barrier.
  - scene.obstacle.shape: [semicircle, none, semicircle, semicircle, semicircle, semicircle]
    scene.obstacle.stretch: [1.0, 1.0, 2.0, 0.6666666666666666, 1.0, 1.0]
    scene.z_periodic: [false, false, false, false, true, false]
    numerics.wall_images: [true, true, true, true, false, true]
    capsule.aspect_ratio: [1.0, 1.0, 1.0, 1.0, 1.0, 0.8333333333333334]
name: "{scene.obstacle.shape}_xi{stretch:.3g}_zper{z_periodic}_ar{aspect_ratio:.3g}_Ca{Ca:g}"

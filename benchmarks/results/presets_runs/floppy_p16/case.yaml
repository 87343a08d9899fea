scene:
  kind: device
  duct_width: 8.0
  duct_height: 4.0
  z_periodic: false
  inlet_length: 12.0
  duct_length: 16.0
  obstacle:
    shape: semicircle
    radius: 2.0
    stretch: 1.0
    offset: 0.0
    edge_radius: 0.0
  diffuser:
    angle_deg: 45.0
    length: 12.0
  mesh:
    h_max: 1.6
    h_min: 0.5
    refine_halfwidth: 2.5
    h_edge: auto
    h_obstacle: auto
    mirror_symmetric: false
  shear_rate: 1.0
  file: null
  outlet_station: null
capsule:
  Ca: 0.2
  Cb: 0.01
  law: neo_hookean
  skalak_C: 1.0
  shape: sphere
  aspect_ratio: 0.8333333333333334
  axis:
  - 0.0
  - 1.0
  - 0.0
  prestress: 0.0
  h_ini: 0.015
  x_ini: null
  center: null
  body_force: null
numerics:
  preset: standard
  degree: 16
  max_degree: null
  upsample: null
  t_end: 60.0
  time_scheme: auto
  dt: null
  step_tol: 0.0002
  steady_tol: null
  volume_correction: false
  ggem_alpha: null
  ggem_cutoff: null
  ggem_local_alpha: true
  solver: auto
  wall_repulsion: 100.0
  wall_repulsion_range: 0.06
  contact_limiter: true
  wall_images: true
  wall_image_range: 3.0
  contact_spacing: 1.0
  contact_max_degree: 256
  multirate: false
  nthreads: 1
output:
  snapshot_every: 1.0
  checkpoint_every: 5.0
  vtk: true
  figures: true
  progress: log

robot: ur5e
tool: hammer
task: hammer
task_options:
  perturb_time: -1.0
  stop_after_success: 1.0
  demo_speed: 1.0
X_WTask:
  translation: [0.45, 0.0, 0.0]
  rotation: {}
task_board: true
base:
  X_WBase:
    translation: [0.0, 0.0, 0.0]
    rotation: {}
  disturbance:
    kind: none
    axes: {}
    band: [0.5, 2.0]
    seed: 0
  kp: [200000.0, 200000.0, 20000.0]
  kd: [4000.0, 4000.0, 400.0]
cameras:
- name: camera0
  eye: [0.35, -0.45, 0.5]
  target: [0.0, 0.0, 0.1]
  width: 128
  height: 128
  fov_y: 27.0
  supersample: 2
  rate: 10.0
  label: true
  mask_fill: [0, 0, 0]
  disturbance:
    kind: none
    axes: {}
    band: [0.5, 2.0]
    seed: 0
  stabilise: false
policy:
  source: demonstrator
  checkpoint: ''
  device: cpu
  trajectory:
    kind: figure_eight
    center: [0.0, 0.0, 0.2]
    size: [0.24, 0.12]
    speed: 0.2
    approach_time: 2.0
  rate: 10.0
  chunk_steps: 8
  chunk_dt: 0.1
control:
  ik_rate: 200.0
  compensate_base_motion: true
  action_frame: task
  gravity_feedforward: true
  joint_velocity_scale: 1.0
  max_tool_speed: 1.5
  max_tool_angular_speed: 6.0
plant:
  time_step: 0.002
  use_sampled_output_ports: true
  penetration_allowance: 0.001
  stiction_tolerance: 0.0001
  contact_model: hydroelastic_with_fallback
  discrete_contact_approximation: lagged
  sap_near_rigid_threshold: 1.0
  contact_surface_representation: polygon
  adjacent_bodies_collision_filters: true
meshcat:
  enabled: true
  port: 0
  record: true
  publish_period: 0.04
duration: 8.0
metrics_start: 0.0
seed: 0

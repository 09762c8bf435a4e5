# Kinova Gen3, nail hammering: locate the nail, draw back, three blows.
# The task's demonstrator (the scripted oracle, seeing only object poses) drives the robot
# through the deployment diagram; the base stands still (the shaking experiments add it).
# Run:  tia simulate diagrams/hammer_gen3.yaml --seed N
robot: gen3
tool: hammer
task: hammer
X_WTask:
  translation: [0.45, 0.0, 0.0]
cameras:
  - name: camera0  # close on the board (about 120 px of 128 across), so the 15 mm nail head spans ~6 px
    eye: [0.20, -0.20, 0.30]
    target: [0.0, 0.0, 0.04]
    width: 128
    height: 128
    rate: 10.0
policy:
  source: demonstrator
  rate: 10.0
  chunk_steps: 8
  chunk_dt: 0.1
task_options:
  perturb_time: -1.0
  stop_after_success: 1.0
duration: 8.0
metrics_start: 0.0
seed: 0

# Kinova Gen3, wine-bottle balancing: lift the bottle with the hook, put its neck in the holder.
# The task's demonstrator (the scripted oracle, seeing only object poses) drives the robot
# through the deployment diagram; the base stands still (the shaking experiments add it).
# Run:  tia simulate diagrams/wine_gen3.yaml --seed N
robot: gen3
tool: hook
task: wine
X_WTask:
  translation: [0.76, 0.0, 0.0]
cameras:
  - name: camera0
    eye: [0.60, -0.45, 0.45]
    target: [0.02, 0.0, 0.10]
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
duration: 22.0
metrics_start: 0.0
seed: 0

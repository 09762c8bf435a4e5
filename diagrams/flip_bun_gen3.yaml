# Kinova Gen3, pan flipping (bun): tilt the food to the far lip, yank the pan back and up, catch it turned over.
# The task's demonstrator (the scripted oracle, seeing only object poses) drives the robot
# through the deployment diagram; the base stands still (the shaking experiments add it).
# Another pan: tool: pan_medium | pan_small | pan_tiny | pan_square (or tia simulate --tool).
# Run:  tia simulate diagrams/flip_bun_gen3.yaml --seed N
robot: gen3
tool: pan_large
task: flip_bun
X_WTask:
  translation: [0.45, 0.0, 0.0]
cameras:
  - name: camera0
    eye: [0.55, -0.50, 0.50]
    target: [0.10, 0.0, 0.15]
    width: 128
    height: 128
    rate: 10.0
policy:
  source: demonstrator
  rate: 10.0
  chunk_steps: 40  # a flip lasts 0.2 s: actions every 20 ms (10 Hz would smooth the yank away)
  chunk_dt: 0.02
task_options:
  perturb_time: -1.0
  stop_after_success: 1.0
duration: 5.0
metrics_start: 0.0
seed: 0

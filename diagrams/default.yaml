# The default deployment: UR5e holding the hammer, tracing a figure-eight over the task frame
# while its base shakes, one 128x128 policy camera at 10 Hz, recorded for meshcat playback.
robot: ur5e
tool: hammer
X_WTask:
  translation: [0.45, 0.0, 0.0]
base:
  disturbance: &base_shake
    kind: sinusoid
    axes:
      x: {amplitude: 0.03, frequency: 0.5}
      y: {amplitude: 0.03, frequency: 2.0, phase: 45.0}
      yaw: {amplitude: 5.0, frequency: 1.0}
cameras:
  - name: camera0
    eye: [0.55, -0.55, 0.60]
    target: [0.0, 0.0, 0.15]
    width: 128
    height: 128
    rate: 10.0
policy:
  source: scripted
  trajectory:
    kind: figure_eight
    center: [0.0, 0.0, 0.20]
    size: [0.24, 0.12]
    speed: 0.2
duration: 10.0
seed: 0

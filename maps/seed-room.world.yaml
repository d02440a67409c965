# The seed's room as a simulated world: the layout, the seed robot's noise,
# and a chair the saved map does not hold.
layout: seed-room.yaml
seed: 11
start: { x_m: 1.5, y_m: 1.0, heading_deg: 90 }
obstacles:
  - { name: chair, x_m: 3.5, y_m: 2.5, width_m: 0.45, depth_m: 0.45, height_m: 0.9, yaw_deg: 20 }
noise:
  lidar_range_fraction: 0.01
  wheel_slip_fraction: 0.02
  wheel_slack_deg: 1.7
  ble_connect_failure_probability: 0.1
  lighting_variation_fraction: 0.2

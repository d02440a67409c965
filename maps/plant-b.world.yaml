# Plant B, simulated: the plant's layout (plant-b.yaml is the same map),
# with the sensors in other places, three of them only in the inventory
# (the camera must find them), and new blue things: a jacket on a hook, a
# patch of blue paint, a blue pipe along the east wall, a blue bin.
layout: plant-b.yaml
seed: 31337
start: { x_m: 1.0, y_m: 0.8, heading_deg: 0 }
sensors:
  - id: pump-1
    ble_address: "D2:10:5A:3C:40:01"
    x_m: 8.61
    y_m: 0.97
    z_m: 0.4
    facing_deg: -90
    radio_range_m: 8
    data: { quantity: velocity_rms, unit: mm/s, sample_rate_hz: 1, values: [1.8, 1.9, 2.1, 2.0, 2.2, 2.0] }
  - id: conveyor-1
    ble_address: "D2:10:5A:3C:40:02"
    x_m: 4.27
    y_m: 3.31
    z_m: 0.35
    facing_deg: 180
    radio_range_m: 6
    data: { quantity: velocity_rms, unit: mm/s, sample_rate_hz: 1, values: [3.1, 3.3, 3.0, 3.6, 3.4, 3.5] }
  - id: compressor-1
    ble_address: "D2:10:5A:3C:40:03"
    x_m: 2.23
    y_m: 9.1
    z_m: 0.7
    facing_deg: 0
    radio_range_m: 10
    data: { quantity: velocity_rms, unit: mm/s, sample_rate_hz: 1, values: [0.9, 1.0, 0.9, 1.1, 1.0, 1.0] }
  - id: motor-1
    ble_address: "D2:10:5A:3C:40:04"
    x_m: 8.8
    y_m: 8.37
    z_m: 0.5
    facing_deg: -90
    radio_range_m: 5
    data: { quantity: velocity_rms, unit: mm/s, sample_rate_hz: 1, values: [2.7, 2.9, 2.8, 3.0, 3.1, 2.9] }
  # Only in the inventory: the camera must find these.
  - id: pump-2
    ble_address: "D2:10:5A:3C:40:05"
    x_m: 8.45
    y_m: 1.83
    z_m: 0.45
    facing_deg: 90
    radio_range_m: 7
    data: { quantity: velocity_rms, unit: mm/s, sample_rate_hz: 1, values: [5.5, 5.9, 6.2, 6.0, 6.6, 7.1] }
  - id: conveyor-2
    ble_address: "D2:10:5A:3C:40:06"
    x_m: 5.73
    y_m: 3.3
    z_m: 0.3
    facing_deg: 0
    radio_range_m: 6
    data: { quantity: velocity_rms, unit: mm/s, sample_rate_hz: 1, values: [2.2, 2.4, 2.3, 2.2, 2.5, 2.4] }
  - id: hall-fan
    ble_address: "D2:10:5A:3C:40:07"
    x_m: 6.0
    y_m: 0.03
    z_m: 0.55
    facing_deg: 90
    radio_range_m: 8
    data: { quantity: velocity_rms, unit: mm/s, sample_rate_hz: 1, values: [4.4, 4.1, 4.6, 4.9, 4.5, 4.8] }
obstacles:
  - { name: pallet, x_m: 1.6, y_m: 3.3, width_m: 0.8, depth_m: 0.6, height_m: 0.15 }
  - { name: cable tray, x_m: 7.6, y_m: 3.4, width_m: 0.15, depth_m: 1.0, height_m: 0.08 }
distractors:
  - { name: blue jacket, x_m: 0.08, y_m: 2.6, width_m: 0.12, depth_m: 0.45, height_m: 0.75, z_m: 0.55, color_rgb: [25, 55, 150] }
  - { name: blue paint, x_m: 3.2, y_m: 0.01, width_m: 0.5, depth_m: 0.02, height_m: 0.3, z_m: 0.25, color_rgb: [30, 70, 190] }
  - { name: blue pipe, x_m: 9.93, y_m: 3.2, width_m: 0.12, depth_m: 2.4, height_m: 0.12, z_m: 0.3, color_rgb: [40, 90, 210] }
  - { name: blue bin, x_m: 6.9, y_m: 5.5, width_m: 0.4, depth_m: 0.4, height_m: 0.5, color_rgb: [20, 50, 180] }
doors:
  - { name: door-a, x_m: 2.0, y_m: 6.1, width_m: 1.0, depth_m: 0.05 }
  - { name: door-b, x_m: 7.5, y_m: 6.1, width_m: 1.0, depth_m: 0.05 }
  - { name: door-c, x_m: 5.1, y_m: 8.5, width_m: 0.05, depth_m: 1.0 }
noise:
  lidar_range_fraction: 0.01
  wheel_slip_fraction: 0.02
  wheel_slack_deg: 1.7
  ble_connect_failure_probability: 0.1
  lighting_variation_fraction: 0.2

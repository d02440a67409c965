# The seed robot: a Nexus 2WD kit with an Arduino, a Raspberry Pi, a Hokuyo
# URG-04LX lidar and an Intel RealSense D435 (DESIGN.md §2). These are also
# rover's built-in defaults; a profile for another robot lists only what differs.
name: nexus-2wd
wheel_diameter_m: 0.145
wheel_base_m: 0.29
gear_ratio: 64
encoder_cpr: 12
encoder_ticks_per_wheel_rev: 1536
encoder_senses_direction: false
wheel_slack_deg: 1.7
pid_left: { kp: 0.5, ki: 1.5, kd: 0.01 }
pid_right: { kp: 0.55, ki: 1.695, kd: 0.011 }
pwm_frequency_hz: 31250
max_wheel_speed_kmh: 3.0
min_reliable_speed_kmh: 0.5
footprint_radius_m: 0.2          # rover's assumption: the seed gives only the 0.29 m track
estimate_turn_rate_deg_s: 45     # rover's assumption, for time estimates
lidar:
  model: Hokuyo URG-04LX
  field_of_view_deg: 240
  step_deg: 0.36
  beam_count: 682
  first_step: 44
  last_step: 725
  min_range_m: 0.02
  max_range_m: 4.095
  reliable_range_m: 3.5
  # Readings past reliable_range_m up to match_range_m are matched, not
  # mapped, at this weight while mapping. 0, the seed's rule: its URG read
  # short there. 0.25 for a lidar that is accurate to match_range_m.
  match_range_m: 4.0
  beyond_reliable_weight: 0
  range_noise_fraction: 0.01
  scan_rate_hz: 10
  mount_forward_m: 0.15
  scan_height_m: 0.125
camera:
  model: Intel RealSense D435
  width_px: 640
  height_px: 480
  frame_rate_hz: 15
  field_of_view_deg: 90
  depth_min_m: 0.2
  depth_max_m: 10
  height_m: 0.15
  behind_bumper_m: 0.055
  floor_visible_from_m: 0.45
  detection_range_m: 4.0
  sensor_hsv: { low: [100, 120, 50], high: [130, 255, 255] }   # rover's: OpenCV HSV, H 0..180
  min_blob_area_px: 30             # rover's: smaller blue specks are noise
  detect_rate_hz: 5                # rover's: frames a looking step runs the detector on
  pitch_deg: 0                     # seed: level (sees the floor from 45 cm ahead)
  obstacle_rate_hz: 2              # rover's: free-floor frames while driving
  obstacle_range_m: 2.0            # rover's: the camera marks obstacles this near
  obstacle_min_height_m: 0.025     # rover's: a face this high over the floor is an obstacle
  free_floor: { median_px: 5, canny_low: 50, canny_high: 150, open_width_px: 7, erode_px: 3 }   # rover's sizes for the seed's steps
  # The real D435's depth over V4L2 (`rover exec --depth v4l2:…`): nominal
  # datasheet values; librealsense's `rs-enumerate-devices -c` gives yours.
  depth: { width_px: 848, height_px: 480, field_of_view_deg: 87, unit_m: 0.001, colour_from_depth_m: [0.015, 0, 0] }
control:
  lqr_q_diag: [0.5, 0.5, 1.0]
  lqr_q_diag_sim: [0.3, 0.3, 1.0]
  lqr_r_diag: [0.1, 0.2]
  waypoint_threshold_m: 0.05
  max_cross_track_error_m: 0.2
ble:
  range_m: 5.0
# modules: the defaults (see `rover modules`); the camera's detector is
# `mobilenet`, the seed's two stages (`hsv` is the first alone, which
# passes blue distractors too).

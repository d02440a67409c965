# Plant B: a second hall built to the plant's drawings (the same walls,
# machines and doors, so the same map), with its sensors in other places,
# three that nobody surveyed, and other blue things about.
# Layout: a 10 m x 10 m hall; wall W1 at y = 6 splits the hall (south) from
# rooms A (north-west) and B (north-east), which wall W2 at x = 5 divides.
# Doors: door-a x 1.5..2.5 and door-b x 7..8 in W1, door-c y 8..9 in W2.
places:
  dock: { x_m: 0.6, y_m: 0.8, heading_deg: 180 }
  start: { x_m: 1.0, y_m: 0.8, heading_deg: 0 }
  hall-centre: { x_m: 5.0, y_m: 1.5, heading_deg: 0 }
  door-a: { x_m: 2.0, y_m: 6.1, heading_deg: 90 }
  door-b: { x_m: 7.5, y_m: 6.1, heading_deg: 90 }
  door-c: { x_m: 5.1, y_m: 8.5, heading_deg: 0 }
  room-a: { x_m: 2.5, y_m: 7.5, heading_deg: 90 }
  room-b: { x_m: 7.5, y_m: 7.5, heading_deg: 90 }
sensors:
  - id: pump-1
    ble_address: "D2:10:5A:3C:40:01"
    x_m: 8.6
    y_m: 0.98
    z_m: 0.4
    description: "feed pump, motor end (south face)"
  - id: conveyor-1
    ble_address: "D2:10:5A:3C:40:02"
    x_m: 4.28
    y_m: 3.3
    z_m: 0.35
    description: "conveyor drive (west face)"
  - id: compressor-1
    ble_address: "D2:10:5A:3C:40:03"
    x_m: 2.22
    y_m: 9.1
    z_m: 0.7
    description: "air compressor (east face)"
  - id: motor-1
    ble_address: "D2:10:5A:3C:40:04"
    x_m: 8.8
    y_m: 8.38
    z_m: 0.5
    description: "fan motor (south face)"
inventory:
  # Installed in the hall; where exactly, nobody wrote down.
  - { ble_address: "D2:10:5A:3C:40:05", id: pump-2, zone: hall, description: "feed pump, bearing housing" }
  - { ble_address: "D2:10:5A:3C:40:06", id: conveyor-2, zone: hall, description: "conveyor tail pulley" }
  - { ble_address: "D2:10:5A:3C:40:07", id: hall-fan, zone: hall, description: "wall fan bracket" }
zones:
  hall: { polygon_m: [[0, 0], [10, 0], [10, 6], [0, 6]] }
  room-a: { polygon_m: [[0, 6.2], [5, 6.2], [5, 10], [0, 10]] }
  room-b: { polygon_m: [[5.2, 6.2], [10, 6.2], [10, 10], [5.2, 10]] }
keepout:
  # The floor in front of the electrical panel must stay clear.
  electrical-panel: { polygon_m: [[0, 4.6], [1.2, 4.6], [1.2, 6], [0, 6]] }

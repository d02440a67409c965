# Named places, known sensors and zones of the plant hall (map frame, metres).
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
    ble_address: "C4:7C:8D:6A:12:01"
    x_m: 7.95
    y_m: 1.4
    z_m: 0.5
    description: "feed pump, drive-end bearing (west face)"
  - id: conveyor-1
    ble_address: "C4:7C:8D:6A:12:02"
    x_m: 5.0
    y_m: 3.65
    z_m: 0.4
    description: "conveyor drive gearbox (north face)"
  - id: compressor-1
    ble_address: "C4:7C:8D:6A:12:03"
    x_m: 1.5
    y_m: 8.55
    z_m: 0.6
    description: "air compressor housing (south face)"
  - id: motor-1
    ble_address: "C4:7C:8D:6A:12:04"
    x_m: 8.15
    y_m: 8.9
    z_m: 0.5
    description: "fan motor, non-drive end (west face)"
zones:
  hall: { polygon_m: [[0, 0], [10, 0], [10, 6], [0, 6]] }
  room-a: { polygon_m: [[0, 6.2], [5, 6.2], [5, 10], [0, 10]] }
  room-b: { polygon_m: [[5.2, 6.2], [10, 6.2], [10, 10], [5.2, 10]] }
keepout:
  # The floor in front of the electrical panel must stay clear.
  electrical-panel: { polygon_m: [[0, 4.6], [1.2, 4.6], [1.2, 6], [0, 6]] }
inventory:
  # Installed in the hall, but nobody wrote down where: the camera finds it.
  - { ble_address: "C4:7C:8D:6A:12:05", id: pump-2, zone: hall, description: "second feed pump (new)" }

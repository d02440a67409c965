# A 10 m x 10 m workshop room like the seed's (scripts/make_seed_room.py):
# pillar at (6.0, 4.5), workbench on the west wall, shelving on the north,
# a machine in the north-east, a cupboard in the south-east corner.
places:
  start: { x_m: 1.5, y_m: 1.0, heading_deg: 90 }
  dock: { x_m: 1.45, y_m: 0.45, heading_deg: -90 }
  centre: { x_m: 5.0, y_m: 5.0, heading_deg: 0 }

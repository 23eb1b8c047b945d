# A real-size single-storey house foundation for the `building` robot: outer walls 10.125 x 8.125 m
# (centre lines), an inner wall across the house and one across its right part (four T junctions),
# a front and a back door, two courses of German Normalformat (NF) bricks, 240 x 115 x 71 mm
# (DIN 105-100; about 3.6 kg), on 10 mm joints. Dimensions are in bond modules (brick + joint =
# 250 mm): centre-line lengths of k + 1/2 modules take whole bricks at the corners, T junctions sit
# k + 1/2 modules from a corner, and a door 4 modules and a joint wide starts k + 1/2 modules and
# half a brick's width from one.
name: house_full
brick: NF
mortar_joint: 0.010
layers: 2
supply: [0.5, 1.5]            # the feeder inside the house, in the back right room, clear of every wall
walls:
  - name: outer
    points: [[-5.0625, -4.0625], [5.0625, -4.0625], [5.0625, 4.0625], [-5.0625, 4.0625]]
    closed: true
    openings:
      - {start: 0.6825, width: 1.01}    # the front door, in the front wall (y = -4.0625)
      - {start: 21.8075, width: 1.01}   # the back door, in the back wall (y = +4.0625), 3.5575 m from its corner
  - name: inner_across
    points: [[-0.9375, -4.0625], [-0.9375, 4.0625]]    # front to back wall, 16.5 modules from the left wall
  - name: inner_right
    points: [[-0.9375, -0.4375], [5.0625, -0.4375]]    # from the first inner wall to the right wall

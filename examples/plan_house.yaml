# The default building plan: a small house for the seed robot (660 x 480 x 300 mm frame).
# Bricks are a 1:5 scale of a 215 x 102.5 x 65 mm brick: 40 x 19 x 12 mm (17 g at 1900 kg/m^3).
# Walls are centre lines on the floor (m, in the world frame W: origin at the centre of the
# frame's floor, x along the 660 mm side). Dimensions are in bond modules (module = brick +
# joint = 42 mm) so that the corners take whole bricks; the door and the T junctions take
# half bats, as in masonry.
name: small_house
brick: {length: 0.040, width: 0.019, height: 0.012}
mortar_joint: 0.002
layers: 2
supply: [0.19, 0.0]           # the feeder beside the house (its table 40 mm high turns each brick to its wall)
walls:
  - name: outer
    points: [[-0.1365, -0.0945], [0.1365, -0.0945], [0.1365, 0.0945], [-0.1365, 0.0945]]
    closed: true
    openings:
      - {start: 0.0725, width: 0.086}   # the front door: two bricks wide, 72.5 mm from the corner
  - name: inner
    points: [[0.0525, -0.0945], [0.0525, 0.0945]]   # T junctions with the front and back walls

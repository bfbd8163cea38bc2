# A second cell for the cell tests (tests/test_cells.py, tests/test_netns.py): the paper's
# bench, conveyors and cassette with three objects only, one of each colour, so that a command
# that is ambiguous in the paper's cell (18 objects) names one object here.
name: cell-b
objects:
- id: workbench
  type: workbench
  position:
  - 0.52
  - 0.0
  - -0.02
  size:
  - 0.52
  - 0.74
  - 0.04
  properties:
    color: grey
- id: conveyor_left
  type: conveyor
  position:
  - 0.2
  - 0.5
  - -0.02
  size:
  - 0.5
  - 0.16
  - 0.04
  properties:
    side: left
    color: black
- id: conveyor_right
  type: conveyor
  position:
  - 0.2
  - -0.5
  - -0.02
  size:
  - 0.5
  - 0.16
  - 0.04
  properties:
    side: right
    color: black
- id: cassette
  type: cassette
  position:
  - 0.5
  - 0.0
  - 0.025
  size:
  - 0.14
  - 0.14
  - 0.05
  properties:
    color: white
- id: H1
  type: hole
  position:
  - 0.535
  - 0.035
  - 0.035
  size:
  - 0.05
  - 0.05
  - 0.03
  parent: cassette
  properties:
    shape: cylindrical
    number: 1
- id: H2
  type: hole
  position:
  - 0.535
  - -0.035
  - 0.035
  size:
  - 0.05
  - 0.05
  - 0.03
  parent: cassette
  properties:
    shape: cubic
    number: 2
- id: H3
  type: hole
  position:
  - 0.465
  - 0.035
  - 0.035
  size:
  - 0.05
  - 0.05
  - 0.03
  parent: cassette
  properties:
    shape: cubic
    number: 3
- id: H4
  type: hole
  position:
  - 0.465
  - -0.035
  - 0.035
  size:
  - 0.05
  - 0.05
  - 0.03
  parent: cassette
  properties:
    shape: cylindrical
    number: 4
- id: G1
  type: manufacturing
  position:
  - 0.62
  - 0.15
  - 0.02
  size:
  - 0.04
  - 0.04
  - 0.04
  properties:
    color: green
    shape: cubic
- id: Y2
  type: manufacturing
  position:
  - 0.62
  - -0.15
  - 0.02
  size:
  - 0.04
  - 0.04
  - 0.04
  properties:
    color: yellow
    shape: cubic
- id: R3
  type: manufacturing
  position:
  - 0.4
  - 0.2
  - 0.02
  size:
  - 0.04
  - 0.04
  - 0.04
  properties:
    color: red
    shape: cylindrical

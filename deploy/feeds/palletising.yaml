# A palletising station's infeed for the paper's cell: an orange part at the far end of the left
# band every 5 s, twelve in all (`benchtalk stack up --feed deploy/feeds/palletising.yaml`).
conveyor: conveyor_left
every_s: 5.0
count: 12
seed: 1
prefix: F
end: far
parts:
  - {color: orange, shape: cubic, size: [0.04, 0.04, 0.04]}
  - {color: orange, shape: cylindrical, size: [0.04, 0.04, 0.04]}
  - {color: white, shape: cubic, size: [0.04, 0.04, 0.04]}

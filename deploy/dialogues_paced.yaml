# Not the paper's: a dialogue played only at a person's pace (`benchtalk demo --paced`,
# `make record`), the sim on the wall clock (--realtime), so that the arm is still moving when
# the user speaks. Same format as deploy/dialogues.yaml, and:
# `while_moving: true`: the line is said once a moving step of the execution the turn before
# started has begun, without waiting for that turn's reply (it comes when the execution ends,
# here after the stop's); `robot_starts` / `robot_includes`: what the reply starts with / says.
# `end`: `{color: C, some_in_no_hole: true}`: at least one object of colour C is in no hole.
scene: shared/scenes/paper.yaml
dialogues:
  - name: stop
    note: >-
      Not the paper's. Dialogue 3's four red objects go into the cassette, and the user says
      "stop" while the arm moves (issue 39): the arm halts, and the execute's reply says what
      was done and what not.
    turns:
      - user: Select all red objects.
        robot: I see four objects that fit the description.
      - user: Apply selection.
        robot: Four objects are selected.
      - user: Put selection into cassette.
      - user: Execute
        robot_starts: I stopped.
        robot_includes: "Not done: "
      - user: stop
        while_moving: true
        robot: Stopping.
    end:
      - {color: red, some_in_no_hole: true}

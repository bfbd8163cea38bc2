"""The perception service: the cell's RGB-D camera frames in, the scene the other services use
out (issue 20).

Inputs: CAMERA_RGBD (RgbdImage from the sim: colour, depth and the calibrated camera), JOINTS
(the tool centre point and whether the gripper holds something).
Outputs: SCENE (SceneState 'perceived': bench, conveyors, cassette and holes, every part with
its position, size, yaw, colour and shape), SCENE_GET (the same, on request).

Rules it keeps: the core (core.py) is pure (arrays in, SceneObjects out); ground truth never
enters it (measure.py compares with the truth for the tests and `benchtalk perceive --truth`
only); ids stay while an object stays put; a part hidden by the arm keeps its last pose; a part
in the gripper follows the tool centre point. Parameters: core.PerceptionParams and config.py.
"""

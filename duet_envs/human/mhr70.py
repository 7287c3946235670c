"""The mhr70 skeleton's keypoint indices, once: SAM 3D Body's 70 keypoints per person.

World convention of the arrays that hold them: (70, 3) per frame, x forward, y left, z up,
metres. Per side, a dict {"left": i, "right": j}; the hands' 20 points each (thumb, index,
middle, ring, pinky; per finger tip, first, second, third joint) start at HAND_FIRST.
"""

from __future__ import annotations

N_MHR70 = 70

NOSE, LEFT_EYE, RIGHT_EYE, LEFT_EAR, RIGHT_EAR = 0, 1, 2, 3, 4
SHOULDER = {"left": 5, "right": 6}
ELBOW = {"left": 7, "right": 8}
HIP = {"left": 9, "right": 10}
KNEE = {"left": 11, "right": 12}
ANKLE = {"left": 13, "right": 14}
FOOT_FIRST = {"left": 15, "right": 18}  # big-toe tip, small-toe tip, heel
FEET = tuple(range(15, 21))
HAND_FIRST = {"right": 21, "left": 42}  # thumb, index, middle, ring, pinky x (tip, 1st, 2nd, 3rd joint)
WRIST = {"right": 41, "left": 62}
OLECRANON = {"left": 63, "right": 64}
CUBITAL_FOSSA = {"left": 65, "right": 66}
ACROMION = {"left": 67, "right": 68}
NECK = 69

# Knuckles (each finger's third joint): index and pinky of each hand.
INDEX_MCP = {"right": HAND_FIRST["right"] + 7, "left": HAND_FIRST["left"] + 7}
PINKY_MCP = {"right": HAND_FIRST["right"] + 19, "left": HAND_FIRST["left"] + 19}

LEFT_SHOULDER, RIGHT_SHOULDER = SHOULDER["left"], SHOULDER["right"]
LEFT_ELBOW, RIGHT_ELBOW = ELBOW["left"], ELBOW["right"]
LEFT_WRIST, RIGHT_WRIST = WRIST["left"], WRIST["right"]
LEFT_HIP, RIGHT_HIP = HIP["left"], HIP["right"]

# The paper's nine joints, in the robots' keypoint order (neck, left/right wrist, left/right
# elbow, left/right shoulder, left/right hip).
NINE_JOINTS = (NECK, LEFT_WRIST, RIGHT_WRIST, LEFT_ELBOW, RIGHT_ELBOW, LEFT_SHOULDER, RIGHT_SHOULDER,
               LEFT_HIP, RIGHT_HIP)
NINE_NAMES = ("neck", "left_wrist", "right_wrist", "left_elbow", "right_elbow", "left_shoulder",
              "right_shoulder", "left_hip", "right_hip")

"""The paper's human-demonstration pipeline (numpy), and simulated human demonstrators feeding it.

pipeline/ (the pipeline's geometry, the same code for real RealSense recordings and for the
simulated people):
- calibration: the depth calibration of SAM 3D Body estimates against the master depth;
- depth: a D435's depth noise and dropouts, and the paper's spatial, temporal and hole-filling
  filters;
- tracking: frozen role binding by box centre, nearest-frame alignment, 10 Hz resampling;
- estimate: BodyEstimate (SAM 3D Body's fields), its output-dict converter, per-frame calibration;
- pose: the nine joints, R_role (the paper's, or derived from a recording's master camera) and
  the base velocity: the robots' 57-number pose;
- process: the whole pipeline on one Recording;
- recording: the recording directory `duet human process` reads, RealSense and YOLO adapters;
- dataset: human datasets (modality "human", no joint block).

sim/ (simulated demonstrators):
- body: the kinematic person (mhr70 keypoints, closed mesh, friction grips);
- plans: the four tasks' plans with human timing;
- scene: HumanScene (task scene, people, cameras) and `ground_truth_keypoints(task, seed)` (70
  world keypoints per person at the 10 Hz steps);
- estimator: the simulated detector and SAM 3D Body;
- alignment: do the people land in the robots' frame (facing +x, left shoulder on +y, vx);
- record: `duet demos record --source human`.

mhr70: the skeleton's keypoint indices (SAM 3D Body's 70 keypoints per person).

The command line (`duet human process | simulate | import-realsense`) lives in duet_envs.cli.human.
"""

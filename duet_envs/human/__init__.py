"""The paper's human-demonstration pipeline (numpy): depth calibration of SAM 3D Body estimates
against a RealSense depth image, and the mapping of two humans into the shared pose space.

This package holds the pipeline's geometry, which the same code applies to real RealSense
recordings and to simulated humans; see duet_envs.human.calibration and duet_envs.human.pose.
"""

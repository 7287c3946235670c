"""Policies for duet-envs: scripted experts (numpy + mink), and later the dual-head ACT (torch).

The env suite reaches this package only through import strings (`duet_envs.policy`)."""

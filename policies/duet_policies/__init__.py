"""Policies for duet-envs: scripted experts (`duet_policies.experts`, numpy + mink) and the
dual-head ACT (`duet_policies.act`, torch).

The env suite reaches this package only through import strings (`duet_envs.policy`)."""

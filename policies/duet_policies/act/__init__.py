"""The paper's dual-head ACT: configuration, model, processing, `duet train`, and the policy that
`duet eval --policy RUN` loads (duet_policies.act.policy:make_policy). Needs the `act` extra."""

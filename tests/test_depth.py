"""Depth as a D435 gives it and the paper's three depth filters (duet_envs.human.pipeline.depth),
and the pipeline through noisy depth."""

import numpy as np
import pytest

from duet_envs.human.pipeline.depth import FILTERS, D435Noise, DepthFilters, _recursive_forward

NOISE = D435Noise(fx=615.0)


def _scene(h=120, w=160):
    """A wall at 3 m with a box 1 m in front of it."""
    z = np.full((h, w), 3.0, np.float32)
    z[30:90, 50:110] = 2.0
    return z


def test_noise_grows_with_depth_squared_and_is_seeded():
    flat = {d: np.full((200, 200), d, np.float32) for d in (1.0, 2.0, 4.0)}
    noisy = {d: NOISE.apply(z, np.random.default_rng(0)) for d, z in flat.items()}
    spread = {d: np.std(out[out > 0] - d) for d, out in noisy.items()}
    assert spread[2.0] / spread[1.0] == pytest.approx(4.0, rel=0.15)
    assert spread[4.0] / spread[2.0] == pytest.approx(4.0, rel=0.1)
    assert spread[2.0] == pytest.approx(NOISE.sigma(2.0), rel=0.1)
    a, b = (NOISE.apply(_scene(), np.random.default_rng(3)) for _ in range(2))
    assert np.array_equal(a, b) and not np.array_equal(a, NOISE.apply(_scene(), np.random.default_rng(4)))
    assert np.allclose(a[a > 0] / 0.001, np.round(a[a > 0] / 0.001), atol=1e-3)  # 1 mm units


def test_dropouts_at_edges_and_in_holes_only_where_depth_was():
    z = _scene()
    z[0:10] = 0.0  # nothing in range
    out = NOISE.apply(z, np.random.default_rng(0))
    assert np.all(out[0:10] == 0)
    edge = np.zeros(z.shape, bool)
    edge[29:31, 50:110] = edge[89:91, 50:110] = edge[30:90, 49:51] = edge[30:90, 109:111] = True
    invalid = out == 0
    assert invalid[edge].mean() > 0.3  # about half beside the box's outline
    interior = np.zeros(z.shape, bool)
    interior[40:80, 60:100] = True
    assert 0.0 < invalid[interior].mean() < 0.05  # a few small holes


def test_recursive_filter_matches_its_definition():
    rng = np.random.default_rng(0)
    z = (3 + 0.01 * rng.standard_normal((20, 900))).astype(np.float32)
    z[:, 300:305] = 0.0
    z[:, 600:] += 0.5
    for alpha in (0.2, 0.5, 0.9):
        want = z.astype(np.float64).copy()
        for u in range(1, z.shape[1]):
            ok = (z[:, u] > 0) & (z[:, u - 1] > 0) & (np.abs(z[:, u] - z[:, u - 1]) < 0.02)
            want[:, u] = np.where(ok, alpha * z[:, u] + (1 - alpha) * want[:, u - 1], z[:, u])
        assert np.allclose(_recursive_forward(z, alpha, 0.02), want, atol=1e-5)


def test_filters_smooth_surfaces_keep_edges_and_fill_holes():
    z = _scene()
    rng = np.random.default_rng(0)
    frames = np.stack([NOISE.apply(z, rng) for _ in range(6)])
    out = DepthFilters()(frames)
    assert np.all(out > 0)  # hole filling leaves none
    box, wall = (slice(40, 80), slice(60, 100)), (slice(100, 120), slice(0, 160))
    # Less at 3 m: its noise (2.3 cm) is above the filters' 20 mm step, so fewer pixels are averaged.
    for region, gain in ((box, 0.8), (wall, 0.9)):
        raw_err = np.abs(frames[-1][region] - z[region])[frames[-1][region] > 0].mean()
        assert np.abs(out[-1][region] - z[region]).mean() < gain * raw_err
    # The box's outline stays sharp: one pixel inside it is the box's depth, one outside the wall's.
    assert np.median(out[-1, 31:89, 51]) == pytest.approx(2.0, abs=0.02)
    assert np.median(out[-1, 31:89, 48]) == pytest.approx(3.0, abs=0.05)


def _fill_holes_whole_frame(frame):
    """Hole filling by its definition: whole-frame rounds until no hole has a valid neighbour."""
    z = np.array(frame, np.float32)
    while True:
        best = np.zeros_like(z)
        best[1:] = np.maximum(best[1:], z[:-1])
        best[:-1] = np.maximum(best[:-1], z[1:])
        best[:, 1:] = np.maximum(best[:, 1:], z[:, :-1])
        best[:, :-1] = np.maximum(best[:, :-1], z[:, 1:])
        fill = (z <= 0) & (best > 0)
        if not fill.any():
            return z
        z[fill] = best[fill]


def test_hole_filling_matches_its_definition_on_wide_holes_and_borders():
    rng = np.random.default_rng(3)
    for trial in range(20):
        z = rng.uniform(0.5, 4.0, (37, 53)).astype(np.float32)
        z[rng.random(z.shape) < rng.uniform(0.05, 0.9)] = 0.0
        if trial % 4 == 0:
            z[5:30, 10:45] = 0.0  # a hole far wider than one round's reach
        if trial == 1:
            z[:] = 0.0  # nothing valid: nothing to fill from
        assert np.array_equal(DepthFilters.fill_holes(z), _fill_holes_whole_frame(z)), trial
    # An isolated valid pixel fills its whole connected hole.
    z = np.zeros((9, 7), np.float32)
    z[4, 3] = 2.5
    assert np.array_equal(DepthFilters.fill_holes(z), np.full((9, 7), 2.5, np.float32))


def test_each_filter_switches_and_the_region_of_interest_filters_the_same():
    rng = np.random.default_rng(1)
    frames = np.stack([NOISE.apply(_scene(), rng) for _ in range(4)])
    results = {name: DepthFilters.only([name])(frames) for name in FILTERS}
    for name in FILTERS:
        assert not np.array_equal(results[name], frames), name
    assert np.array_equal(DepthFilters.only([])(frames), frames)
    with pytest.raises(ValueError, match="unknown depth filter"):
        DepthFilters.only(["median"])
    roi = (35, 85, 55, 105)
    full, part = DepthFilters()(frames), DepthFilters()(frames, roi=roi)
    r = (slice(None), slice(roi[0], roi[1]), slice(roi[2], roi[3]))
    assert np.allclose(part[r], full[r], atol=1e-5)
    assert np.array_equal(part[:, :2], frames[:, :2])  # far outside it, untouched


def test_pipeline_calibrates_through_noisy_filtered_depth():
    from duet_envs.human.pipeline.pose import NINE_JOINTS
    from duet_envs.human.pipeline.process import run_pipeline
    from duet_envs.human.sim.estimator import EstimatorNoise
    from duet_envs.human.sim.record import simulated_recording
    from duet_envs.human.sim.scene import HumanScene

    scene = HumanScene("BoardTilting", master_size=(240, 320), head_size=16)  # D435 depth by default
    ep = scene.run(0, max_seconds=0.4)
    scene.close()
    rec, truth = simulated_recording(ep, EstimatorNoise.named("none"), seed=0)
    assert rec.depth_filtered == () and (rec.depth == 0).any()
    for filters in (DepthFilters(), None):
        res = run_pipeline(rec, depth_filters=filters)
        for role in ("g1", "vega1"):
            err = np.linalg.norm(res.keypoints[role][:, list(NINE_JOINTS)]
                                 - truth["keypoints"][role][:, list(NINE_JOINTS)], axis=-1)
            assert res.valid[role].all() and err.mean() < 0.04, (filters, role, err.mean())

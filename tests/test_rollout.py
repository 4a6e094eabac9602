"""The long-term rollout: rounds, history blending, events, task switching, outputs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ssomotion.body.motion import Motion
from ssomotion.errors import SSOMotionError, ValueRangeError
from ssomotion.synthesis.api import Synthesizer, run_rollout, save_motion
from ssomotion.synthesis.rollout import (
    DenoiseStepEvent, RolloutConfig, RoundDone, RoundStarted, TaskSwitched, _point_along, clip_norm,
)



@pytest.fixture(scope="module")
def synth(tiny_ckpt):
    return Synthesizer(tiny_ckpt)


@pytest.fixture(scope="module")
def demo(synth):
    return synth.prepare(None)


def test_clip_norm_and_point_along():
    d = np.array([[3.0, 4.0, 0.0], [0.1, 0.0, 0.0]])
    out = clip_norm(d)
    assert np.linalg.norm(out[0]) == pytest.approx(1.0, abs=1e-5) and np.allclose(out[1], d[1], atol=1e-5)
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    np.testing.assert_allclose(_point_along(path, np.array([0.2, 0.1]), 1.3), [1.0, 0.5])
    np.testing.assert_allclose(_point_along(path, np.array([0.0, 0.0]), 10.0), [1.0, 2.0])


@pytest.mark.slow
def test_rollout_events_rounds_and_blending(synth, demo):
    cfg = RolloutConfig(steps=3, extra_rounds=0, num_samples=2, seed=1, guidance=False)
    ro, plan = synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), cfg)
    assert [p.action for p in plan] == ["walk"]
    events = list(ro)
    kinds = [type(e).__name__ for e in events]
    assert kinds[0] == "RoundStarted" and kinds[-1] == "Finished"
    rounds = [e for e in events if isinstance(e, RoundDone)]
    steps = [e for e in events if isinstance(e, DenoiseStepEvent)]
    assert len(steps) == 3 * len(rounds) and all(e.x0.shape == (2, 30, 69) for e in steps)
    started = [e for e in events if isinstance(e, RoundStarted)]
    assert started[0].maps["down"].depth.shape == (101, 101)
    res = events[-1].result
    # H = 5 start frames + 25 new frames per round
    assert res.params.shape == (2, 5 + 25 * len(rounds), 69) and len(res.actions) == res.params.shape[1]
    assert np.isfinite(res.params).all()
    # the motion starts where asked: frame 0 is the start pose blended 1/6 toward the
    # (random, untrained) model's first frame
    j = Motion(res.params[0, :1]).joints(synth.body)[0]
    assert np.linalg.norm(j[0, :2] - [-0.3, -0.25]) < 0.5
    assert all(e.samples == (0, 1) for e in steps + started)  # both samples ran every round (no cap left)
    # one TaskSwitched per task and sample
    assert sorted(e.sample for e in events if isinstance(e, TaskSwitched)) == [0, 1]
    assert res.lengths.tolist() == [res.params.shape[1]] * 2 and res.sample_timeouts == ((0,), (0,)) == (res.timeouts,) * 2


@pytest.mark.slow
def test_rollout_is_deterministic_given_a_seed(synth, demo):
    cfg = RolloutConfig(steps=2, extra_rounds=0, seed=5, guidance=False)
    a = synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), cfg)[0].run()
    b = synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), cfg)[0].run()
    c = synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), RolloutConfig(steps=2, extra_rounds=0, seed=6, guidance=False))[0].run()
    np.testing.assert_array_equal(a.params, b.params)
    assert not np.array_equal(a.params, c.params)
    # the CLI's loop (progress bars, Ctrl-C) returns the same result
    d = run_rollout(synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), cfg)[0], progress=False)
    np.testing.assert_array_equal(a.params, d.params)
    assert d.actions == a.actions and d.rounds == a.rounds


TWO_WALKS = "walk to 0.5 0.4, then walk to -0.3 -0.25"


@pytest.mark.slow
def test_each_sample_goes_through_the_plan_on_its_own(synth, demo, tmp_path):
    """A 3-sample rollout where the samples switch tasks and finish at different rounds
    (a loose walk tolerance lets the untrained model reach some goals early): sample k is
    the 1-sample rollout seeded with sample k's seed -- its motion, length, tasks and
    timeouts -- and each round batches only the samples still running."""
    cfg = RolloutConfig(steps=3, extra_rounds=1, num_samples=3, seed=0, walk_tolerance=0.8, guidance=False)
    assert cfg.seeds[0] == 0 and len(set(cfg.seeds)) == 3
    ro, plan = synth.rollout(demo, TWO_WALKS, (-0.3, -0.25, 0.0), cfg)
    assert [p.action for p in plan] == ["walk", "walk"]
    events = list(ro)
    res = events[-1].result
    assert len(set(res.lengths.tolist())) > 1, "the samples should finish at different rounds"
    t = res.params.shape[1]
    assert t == res.lengths.max() and res.sample_tasks.shape == (3, t) and all(len(a) == t for a in res.sample_actions)
    for k, seed in enumerate(cfg.seeds):
        one = synth.rollout(demo, TWO_WALKS, (-0.3, -0.25, 0.0), replace(cfg, num_samples=1, seed=seed))[0].run()
        n = int(res.lengths[k])
        assert one.params.shape == (1, n, 69) and res.sample(k).shape == (n, 69)
        np.testing.assert_allclose(res.sample(k), one.params[0], atol=1e-3)
        assert res.sample_timeouts[k] == one.timeouts
        np.testing.assert_array_equal(res.sample_tasks[k, :n], one.tasks)
        assert res.sample_actions[k][:n] == one.actions
        # padding: the last frame repeated
        assert (res.params[k, n:] == res.params[k, n - 1]).all() and (res.sample_tasks[k, n:] == one.tasks[-1]).all()
    # sample 0's are the old single-sample fields
    assert res.actions == res.sample_actions[0] and res.timeouts == res.sample_timeouts[0]
    np.testing.assert_array_equal(res.tasks, res.sample_tasks[0])
    # a round batches the samples still running, each on its own task
    started = [e for e in events if isinstance(e, RoundStarted)]
    rounds_run = {k: sum(k in e.samples for e in started) for k in range(3)}
    assert rounds_run == {k: (int(n) - 5) // 25 for k, n in enumerate(res.lengths)}
    for e in events:
        if isinstance(e, DenoiseStepEvent):
            assert e.x0.shape == (len(e.samples), 30, 69)
        if isinstance(e, RoundDone):
            assert e.params.shape[0] == 3
    switched = [e for e in events if isinstance(e, TaskSwitched)]
    assert sorted((e.sample, e.task_index) for e in switched) == [(k, i) for k in range(3) for i in range(2)]
    assert {(e.sample, e.task_index) for e in switched if e.reason == "timeout"} == \
        {(k, i) for k in range(3) for i in res.sample_timeouts[k]}
    # samples on different tasks shared a round
    assert any(len({int(res.sample_tasks[k, 5 + 25 * e.round]) for k in e.samples}) > 1 for e in started)
    # the motion file of a later sample is that sample's own motion
    out = save_motion(tmp_path / "m.npz", res, synth.body, instruction=TWO_WALKS, scene=demo.name, seed=0,
                      checkpoint=synth.checkpoint, config=cfg, sample=1)
    with np.load(out) as z:
        n = int(res.lengths[1])
        np.testing.assert_array_equal(z["params"], res.sample(1))
        assert z["task"].shape == (n,) and z["action"].shape == (n,) and z["timeouts"].tolist() == list(res.sample_timeouts[1])
        assert z["samples"].shape == res.params.shape and z["lengths"].tolist() == res.lengths.tolist()


@pytest.mark.slow
def test_guided_batched_round_matches_the_single_sample_round(synth, demo):
    """Scene guidance acts on each sample alone: the first guided round of a 2-sample
    rollout is each sample's 1-sample round. (Over many guided rounds the samples'
    float-rounding differences grow like any small perturbation, so only one is compared.)"""
    cfg = RolloutConfig(steps=3, extra_rounds=0, num_samples=2, seed=4, guidance=True)

    def first_round(c):
        events = iter(synth.rollout(demo, "sit on the sofa", (-0.3, -0.25, 0.0), c)[0])
        params = next(e.params for e in events if isinstance(e, RoundDone))
        events.close()
        return params

    both = first_round(cfg)
    for k, seed in enumerate(cfg.seeds):
        np.testing.assert_allclose(both[k], first_round(replace(cfg, num_samples=1, seed=seed))[0], atol=1e-4)


@pytest.mark.slow
def test_the_guidance_form_comes_from_the_guidance_config_unless_overridden(synth, demo):
    """``RolloutConfig.guidance_via`` None keeps the :class:`GuidanceConfig`'s ``via``; set,
    it overrides it: a rollout given ``GuidanceConfig(via="model")`` samples exactly as one
    told ``guidance_via="model"``, and not as the default ``x0`` form (walks get the
    per-step guidance here, as in the official code)."""
    from ssomotion.model.config import ACTIONS, GuidanceConfig

    def first_round(cfg, gcfg=GuidanceConfig(step_actions=ACTIONS)):
        rollout, _ = synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), cfg)
        rollout.guidance_config = gcfg
        events = iter(rollout)
        params = next(e.params for e in events if isinstance(e, RoundDone))
        events.close()
        return params

    cfg = RolloutConfig(steps=3, seed=2)
    via_config = first_round(cfg, GuidanceConfig(via="model", step_actions=ACTIONS))
    np.testing.assert_array_equal(via_config, first_round(replace(cfg, guidance_via="model")))
    assert not np.allclose(via_config, first_round(cfg), atol=1e-5)
    np.testing.assert_array_equal(first_round(cfg), first_round(replace(cfg, guidance_via="x0"), GuidanceConfig(via="model", step_actions=ACTIONS)))


def test_sample_seeds_and_their_checks(synth, demo):
    assert RolloutConfig(seed=9).seeds == (9,)
    assert RolloutConfig(num_samples=2, seed=9, sample_seeds=(3, 4)).seeds == (3, 4)
    assert RolloutConfig(num_samples=2, seed=9).seeds[1] == int(np.random.SeedSequence([9, 1]).generate_state(1)[0])
    with pytest.raises(ValueRangeError, match="expected 3 seeds"):
        synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), RolloutConfig(num_samples=3, sample_seeds=(1, 2)))
    with pytest.raises(ValueRangeError, match="num_samples"):
        synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), RolloutConfig(num_samples=0))


def test_blend_is_continuous(synth, demo):
    """Blending leaves the old frames before the overlap and the new frames after it."""
    ro, _ = synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), RolloutConfig(steps=1, guidance=False))
    rng = np.random.default_rng(0)
    old = rng.normal(0, 0.1, (1, 12, 69))
    new = rng.normal(0, 0.1, (1, 30, 69))
    out = ro._blend(old, new)
    assert out.shape == (1, 12 + 25, 69)
    np.testing.assert_array_equal(out[:, :7], old[:, :7])
    np.testing.assert_array_equal(out[:, 12:], new[:, 5:])
    w = np.linspace(0, 1, 7)[1:-1]
    np.testing.assert_allclose(out[0, 7:12, 66:], (1 - w)[:, None] * old[0, 7:, 66:] + w[:, None] * new[0, :5, 66:])


@pytest.mark.slow
def test_guided_sit_rollout_and_motion_file(synth, demo, tmp_path):
    cfg = RolloutConfig(steps=2, extra_rounds=0, seed=0, guidance=True, history=4)
    ro, plan = synth.rollout(demo, "sit on the sofa", (-0.3, -0.25, 0.0), cfg)
    assert plan[-1].action == "sit"
    result = ro.run()
    out = save_motion(tmp_path / "m.npz", result, synth.body, instruction="sit on the sofa", scene=demo.name, seed=0,
                      checkpoint=synth.checkpoint, config=cfg)
    with np.load(out) as z:
        t = z["params"].shape[0]
        assert z["params"].shape == (t, 69) and z["joints"].shape == (t, 22, 3)
        assert set(z["action"].tolist()) <= {"walk", "sit"} and z["task"].shape == (t,)
        assert str(z["instruction"]) == "sit on the sofa" and str(z["scene"]) == "demo_room" and int(z["fps"]) == 30
        assert "mannequin" in str(z["body_model"])
        assert int(z["round_frames"]) == 30 and int(z["history"]) == 4 and (t - 4) % (30 - 4) == 0


def test_missing_checkpoint_and_bad_instruction(tmp_path, synth, demo):
    with pytest.raises(SSOMotionError, match="no such checkpoint"):
        Synthesizer(tmp_path / "nope.pt")
    with pytest.raises(SSOMotionError, match="has"):
        synth.rollout(demo, "sit on the piano", (-0.3, -0.25, 0.0))


def test_start_inside_furniture_moves_to_the_nearest_free_spot(synth, demo, caplog):
    sofa = next(o for o in demo.scene.objects if o.category == "sofa")
    cx, cy = sofa.bbox.mean(0)[:2]
    ro, plan = synth.rollout(demo, "walk to 0.5 0.4", (float(cx), float(cy), 0.0), RolloutConfig(steps=1, guidance=False))
    assert "moved" in caplog.text and "nearest free spot" in caplog.text
    start = plan[0].start_xy
    assert demo.planner.navigator.map("loose").is_walkable(np.asarray(start)[None])[0]
    assert np.linalg.norm(start - [cx, cy]) > 0.2


def test_video_renders_and_leaves_pyvista_on_screen(synth, demo, tmp_path):
    import imageio.v2 as imageio
    import pyvista as pv

    from ssomotion.synthesis.targets import standing_params
    from ssomotion.synthesis.video import render_motion_video

    before = pv.OFF_SCREEN
    params = np.repeat(standing_params(synth.body, (-0.3, -0.25), 0.0, demo.floor_z)[None], 3, 0)
    out = render_motion_video(demo, params, synth.body, tmp_path / "m.mp4", size=(320, 240))
    reader = imageio.get_reader(str(out))
    assert reader.count_frames() == 3 and reader.get_data(0).std() > 5
    assert pv.OFF_SCREEN == before  # the viewer opened after a video must still get a window


def test_history_is_in_painted_down_to_inpaint_min_t(synth, demo):
    """With ``inpaint_min_t = 0`` a round's history frames come out as they went in, so
    blending them changes nothing; with in-painting stopped early (the official 50, the
    default) the (untrained) model's own version of them is blended in."""
    start = None
    out = {}
    for min_t in (0, 1000):
        cfg = RolloutConfig(steps=2, extra_rounds=0, guidance=False, foot_lock=False, seed=2, inpaint_min_t=min_t,
                            boundary="blend")
        ro, _ = synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), cfg)
        start = ro.start_params
        first = next(e for e in ro if isinstance(e, RoundDone))
        out[min_t] = first.params[0, :5]
    joints = {k: Motion(v.astype(np.float32)).joints(synth.body) for k, v in out.items()}  # (the root's axis-angle
    ref = Motion(np.repeat(start[None], 5, 0).astype(np.float32)).joints(synth.body)  # may flip sign near pi)
    np.testing.assert_allclose(joints[0], ref, atol=1e-4)
    assert np.abs(joints[1000] - ref).max() > 1e-2
    assert RolloutConfig().inpaint_min_t == 50 and RolloutConfig().foot_lock


def test_inertialised_rounds_keep_the_history_exact(synth, demo):
    """With the default boundary the history is never rewritten (the untrained model's own
    version of it is not blended in), whatever the in-painting."""
    cfg = RolloutConfig(steps=2, extra_rounds=0, guidance=False, foot_lock=False, seed=2)
    ro, _ = synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), cfg)
    first = next(e for e in ro if isinstance(e, RoundDone))
    np.testing.assert_array_equal(first.params[0, :5], np.repeat(ro.start_params[None], 5, 0).astype(np.float32))
    with pytest.raises(ValueRangeError, match="boundary"):
        synth.rollout(demo, "walk to 0.5 0.4", (-0.3, -0.25, 0.0), replace(cfg, boundary="splice"))[0].run()


@pytest.mark.slow
def test_tracks_roll_their_own_plans_out_from_their_own_starts(synth, demo):
    """:meth:`Rollout.of_tracks` (an evaluation's room in one batch): a walk and a sit from
    different starts with their own seeds, rounds, clean-ups and all, each track is the
    1-sample rollout of its plan from its start with its seed."""
    from ssomotion.synthesis.rollout import Rollout, Track

    cfg = RolloutConfig(steps=2, extra_rounds=0, guidance=False)
    runs_ = [("walk to 0.5 0.4", (-0.3, -0.25, 0.0), 7), ("sit on the sofa", (0.2, -0.4, 90.0), 8)]
    alone, tracks = [], []
    for instruction, start, seed in runs_:
        ro, plan = synth.rollout(demo, instruction, start, replace(cfg, seed=seed))
        alone.append(ro.run())
        tracks.append(Track(plan, ro.start_params, seed))
    both = Rollout.of_tracks(synth.model, synth.diffusion, synth.body, demo.occ, tracks, cfg,
                             floor_z=demo.floor_z).run()
    assert both.params.shape[0] == 2 and both.sample_actions[1][-1] == "sit" and "sit" not in both.sample_actions[0]
    for k, one in enumerate(alone):
        assert int(both.lengths[k]) == one.params.shape[1] and both.sample_timeouts[k] == one.timeouts
        # 5e-3, was 2e-3: the foot-spike repair rebuilds most frames of the tiny random
        # model's jittery motion (identically in both), and the refinement after it turns
        # the batch's float rounding into up to 0.0047 rad in a few sit frames
        np.testing.assert_allclose(both.sample(k), one.params[0], atol=5e-3)
    with pytest.raises(ValueRangeError, match="no tracks"):
        Rollout.of_tracks(synth.model, synth.diffusion, synth.body, demo.occ, [], cfg)

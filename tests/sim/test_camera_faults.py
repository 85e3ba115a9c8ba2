"""Fault knobs of a camera (issue 16): bursts of lost frames, latency jitter, duplicated frames, a
camera that stops, occluders passing, spurious blobs; and skills that meet them end their episodes
with a reason, never an exception."""

import dataclasses

import numpy as np
import pytest

from vismanip.bench.campaign import build_world, run_trial
from vismanip.bench.scenario import load_scenario
from vismanip.errors import ConfigError
from vismanip.sim.config import CameraConfig

pytestmark = pytest.mark.sim


def _with_faults(name: str, **knobs):
    sc = load_scenario(name)
    return dataclasses.replace(sc, cameras=tuple(dataclasses.replace(c, **knobs) for c in sc.cameras))


def _frames(scenario, seconds: float = 1.0):
    world = build_world(scenario)
    try:
        world.reset(rng=np.random.default_rng(1))
        cam = next(iter(world.cameras.values()))
        out = cam.on_step(world.step_count, world.data, world.renderer)  # step 0, as the runner does
        for _ in range(int(seconds / world.dt)):
            world.step()
            out += cam.on_step(world.step_count, world.data, world.renderer)
        return out, cam
    finally:
        world.close()


def test_losses_come_in_bursts():
    frames, cam = _frames(_with_faults("standard", drop_probability=0.1, drop_burst_frames=5.0, noise_sigma=0.0))
    idx = np.array([f.index for f in frames])
    gaps = np.diff(idx) - 1
    assert cam.frames_dropped > 0 and gaps.max() >= 3  # runs of lost frames, not single losses
    assert gaps.sum() <= cam.frames_dropped  # every gap is a counted loss


def test_latency_jitter_delays_and_may_reorder_arrivals():
    frames, cam = _frames(_with_faults("standard", latency_jitter_s=0.03, noise_sigma=0.0))
    extra = np.array([f.t_arrival_s - f.t_capture_s - cam.cfg.latency_s for f in frames])
    assert extra.min() >= 0.0 and extra.max() <= 0.03 and extra.std() > 0.005
    arrivals = [f.t_arrival_s for f in frames]
    assert any(b < a for a, b in zip(arrivals, arrivals[1:], strict=False))  # out of capture order


def test_duplicates_repeat_a_frame_one_period_later():
    frames, cam = _frames(_with_faults("standard", duplicate_probability=0.3, noise_sigma=0.0))
    idx = [f.index for f in frames]
    dups = [i for i in set(idx) if idx.count(i) == 2]
    assert dups
    a, b = [f for f in frames if f.index == dups[0]]
    assert b.t_arrival_s - a.t_arrival_s == pytest.approx(1.0 / cam.cfg.rate_hz) and b.rgb is a.rgb


def test_a_camera_that_stops_delivers_nothing_after():
    frames, _ = _frames(_with_faults("standard", stop_after_s=0.3, noise_sigma=0.0))
    assert frames and max(f.t_capture_s for f in frames) <= 0.3


@pytest.mark.parametrize("knobs", [
    {"drop_probability": 0.2, "drop_burst_frames": 6.0},
    {"latency_jitter_s": 0.04},
    {"duplicate_probability": 0.3},
    {"stop_after_s": 0.4},
])
@pytest.mark.parametrize("scenario, skill", [("standard", "catch-mono"), ("kinect-intercept", "intercept-blur"),
                                             ("stereo-standard", "catch-stereo"), ("toss", "toss")])
def test_skills_meet_each_fault_with_a_reasoned_outcome(scenario, skill, knobs):
    tr, _ = run_trial(_with_faults(scenario, **knobs), skill, index=1, seed=7)
    assert isinstance(tr.reason, str) and tr.reason  # an outcome with its reason; no exception


def test_occluders_sweep_across_the_image_dark_and_near():
    frames, cam = _frames(_with_faults("kinect-intercept", occluder_rate_hz=4.0, occluder_duration_s=0.2, noise_sigma=0.0), 1.5)
    clean, _ = _frames(_with_faults("kinect-intercept", noise_sigma=0.0), 1.5)
    dark = [float(np.mean(np.all(f.rgb == (38, 34, 30), axis=2))) for f in frames]
    assert max(dark) > 0.05 and min(dark) == 0.0  # some frames are partly covered, others not at all
    covered = [f for f, d in zip(frames, dark, strict=True) if d > 0.01]
    centres = [np.mean(np.nonzero(np.all(f.rgb == (38, 34, 30), axis=2))[1]) for f in covered[:3]]
    assert len(set(np.round(centres))) > 1  # it moves across the image
    f = covered[0]
    mask = np.all(f.rgb == (38, 34, 30), axis=2)
    assert np.allclose(f.depth_m[mask], 0.3)  # near, in the depth image too
    assert np.array_equal(clean[0].rgb, frames[0].rgb) or dark[0] > 0  # nothing else changed


def test_spurious_blobs_have_the_target_colour():
    frames, _ = _frames(_with_faults("standard", spurious_probability=0.5, noise_sigma=0.0))
    hit = [float(np.mean(np.all(f.rgb == (205, 225, 60), axis=2))) > 0 for f in frames]
    assert 0.2 < np.mean(hit) < 0.8


@pytest.mark.parametrize("scenario, skill, knobs", [
    ("standard", "catch-mono", {"occluder_rate_hz": 3.0}),
    ("kinect-intercept", "intercept-blur", {"occluder_rate_hz": 3.0}),
    ("standard", "catch-mono", {"spurious_probability": 0.3}),
    ("stereo-standard", "catch-stereo", {"spurious_probability": 0.3}),
])
def test_skills_meet_occluders_and_spurious_blobs_with_a_reasoned_outcome(scenario, skill, knobs):
    tr, _ = run_trial(_with_faults(scenario, **knobs), skill, index=1, seed=7)
    assert isinstance(tr.reason, str) and tr.reason


def test_fault_knobs_are_validated():
    with pytest.raises(ConfigError, match=r"cameras\[hand\]\.spurious_rgb"):
        CameraConfig(name="hand", spurious_rgb=(300, 0, 0))
    with pytest.raises(ConfigError, match=r"cameras\[hand\]\.occluder_rate_hz"):
        CameraConfig(name="hand", occluder_rate_hz=-1.0)
    with pytest.raises(ConfigError, match=r"cameras\[hand\]\.drop_burst_frames"):
        CameraConfig(name="hand", drop_burst_frames=0.5)
    with pytest.raises(ConfigError, match=r"cameras\[hand\]\.stop_after_s"):
        CameraConfig(name="hand", stop_after_s=-1.0)

"""The options of the interception skills (:class:`InterceptSkillConfig`) and the blur analysis'
settings for the lab's RGB-D camera (:func:`lab_blur_config`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from ...camera.kinect import KINECT_EXPOSURE_S
from ...vision.depth_blobs import THESIS_AREA_RANGE_MM2
from ...vision.motion_blur import BlurConfig

__all__ = ["InterceptSkillConfig", "lab_blur_config"]


def lab_blur_config(camera_cfg=None, depth_exposure_fraction: float | None = None, **overrides) -> BlurConfig:
    """The blur analysis' settings for the lab's RGB-D camera.

    The lab (``vismanip.sim.camera``) renders the depth image once, at the sub-frame nearest
    mid-exposure: with K = 8 sub-frames that is sub-frame 3 or 4 (the two are equally near; the
    floating-point tie goes either way, about 3:1 for sub-frame 3 in the kinect-intercept
    scenario), i.e. the exposure fraction 0.5 -+ 1/16. ``depth_exposure_fraction`` is therefore
    0.5: the depth silhouette sits at the streak's centre and the sign of the motion cannot be
    read from the frame (:class:`~vismanip.skills.intercept.velocity.VolumePrior` chooses it).
    The Kinect's depth noise coefficient is taken from the camera config when given.

    >>> lab_blur_config().depth_exposure_fraction, lab_blur_config(theta_mode="zero").theta_mode
    (0.5, 'zero')
    """
    kw: dict[str, Any] = {"depth_exposure_fraction": 0.5 if depth_exposure_fraction is None else depth_exposure_fraction}
    if camera_cfg is not None and getattr(camera_cfg, "depth_noise_coeff", 0.0) > 0:
        kw["depth_noise_coeff"] = float(camera_cfg.depth_noise_coeff)
    kw.update(overrides)
    return BlurConfig(**kw)


# the options of InterceptSkillConfig that take one of a few words
_CHOICES = {
    "trajectory": ("sigmoid", "pass-through"),
    "accel": ("limit", "arrive", "thesis"),
    "depth_from": ("median", "center"),
    "theta_mode": ("depth", "zero", "edges"),
    "sign_prior": ("volume", "none"),
    "first_vz": ("zero", "volume"),
    "first_frame_axes": ("all", "measured"),
    "rendezvous": ("reaction", "earliest"),
    "second_frame_velocity": ("frames", "blur"),
}


@dataclass(frozen=True)
class InterceptSkillConfig:
    """Options of the interception skills (:mod:`vismanip.skills.intercept`).

    reaction_s : the predefined interval t, s (the scenario's ``extras["reaction_s"]`` wins).
    trajectory : "sigmoid" (rest-to-rest sigmoid blocks, Ch. III) or "pass-through" (eq. 44's
        constant acceleration, at the target at the deadline while moving, then braking).
    accel : the sigmoid blocks' acceleration, "limit", "arrive" or "thesis".
    limit_fraction : plan within this fraction of the arm's velocity and acceleration limits.
    range_margin_rad : plan this far inside the joint ranges, rad. The lab's limit filter (like
        a real controller) keeps 0.01 rad from the range ends; a plan to the very end (the CRS
        shoulder rests at its lower limit, 0) was held there by the filter while the plan went
        on, so the arm fell behind its reference and every later command was clipped.
    area_range_mm2 : accepted blob areas at their depth, mm^2.
    background_margin_m : foreground = at least this much closer than the background, m.
    near_margin_m : blobs whose median depth is within this of the sensor's minimum are ignored, m.
    border_px : blobs closer than this to the image border are ignored, px.
    max_lost_fraction : blobs whose surrounding pixels have lost their depth return (valid in
        the background, none now: something nearer than the minimum range) above this fraction
        are ignored (the object is partly too near to be measured).
    depth_from : "median" (blob median) or "center" (the centre pixel, eqs. 46-47).
    depth_to_center_m : added to the measured depth, m (None: the scenario's object radius).
    gate_m : the second frame's blob must lie this close to the prediction from the first, m.
    theta_mode : eqs. 14-15's angle: "edges" (default: from the depth difference between the
        object's two edges along the motion, so that a round object's own curvature is not read
        as an angle), "depth" (centre and edge, as printed), or 0 ("zero").
    sign_prior : "volume" (:meth:`~vismanip.skills.intercept.velocity.VolumePrior.sign`) or
        "none" (keep the estimator's arbitrary sign).
    replan_on_second_frame : (blur) re-plan when the second frame arrives (with the velocity
        that ``second_frame_velocity`` names).
    second_frame_velocity : (blur) the velocity the second-frame re-plan uses: "frames"
        (default: the displacement between the two positions, as the two-frame baseline; on the
        200 seed-0 throws its median error was 0.13 m/s against 0.44 m/s for "blur") or "blur"
        (the thesis: the blur's in-plane velocity completed by eq. 23's depth difference).
    check_sign_on_second_frame : (blur) flip the blur velocity if the displacement between the
        two frames disagrees with it (what ``second_frame_velocity = "blur"`` then uses; with
        "frames" the flip is only reported, ``sign_flipped_on_second_frame``: whether the
        first frame's sign was wrong).
    min_depth_m, max_depth_m : the sensor's valid depth, m (None: the scenario's
        ``extras["depth_range_m"]``, else the Kinect's default range 0.8-4.0 m).
    exposure_s : RGB exposure T, s (the scenario's ``extras["exposure_s"]`` wins).
    depth_exposure_fraction : when in the exposure the depth image is taken (None: the lab's, 0.5).
    nearest_reachable_target : aim at the nearest reachable point when the IK is outside the
        joint ranges (False: the thesis' clipped joint targets).
    rendezvous : where the arm goes: "reaction" (the thesis: the object's position predicted
        one reaction interval after the first frame) or "earliest" (default: the earliest point
        of the predicted path inside the volume at which the arm can be waiting, searched over
        ``rendezvous_horizon_s`` in steps of ``rendezvous_step_s`` with ``rendezvous_slack_s``
        to spare; :func:`~vismanip.planning.interception.earliest_rendezvous`; the reaction
        point when no such point is in reach).
    first_vz : (blur) the depth velocity assumed until the second frame: "zero" (the thesis)
        or "volume" (the one, within ``first_vz_max_mps``, whose prediction lies nearest the
        working volume, with the perspective term it implies;
        :meth:`~vismanip.skills.intercept.velocity.VolumePrior.vz`).
    first_frame_axes : (blur) what the first-frame plan moves along: "measured" (default: only
        the world axes whose velocity the blur measures - x and z at the thesis' mounting; the
        tool stays where it is along the camera's depth axis until the second frame gives v_z,
        the assumption of the thesis' own reachable-volume analysis, Ch. IV eqs. 54-57) or
        "all" (the prediction with v_z = 0 along every axis).
    first_frame_min_depth_m : (blur) a first detection nearer than this does not move the arm;
        it waits for the second frame (0: always move). At 0.4-0.6 m the first estimate's
        median speed error was 45 % (against 9-23 % farther), mostly the image motion of the
        unmeasured v_z. 0.6 m was chosen on the seed-0 campaign; with the final defaults it
        adds 4 interceptions of 200 there (0.94 against 0.92) and 1 on seed 1 (0.95 against
        0.945): a small gain, kept because the first estimates it discards are that poor.
    self_filter : remove the arm itself from the depth image before detection, once it has
        moved (its links as capsules from the joint reference at the frame's capture time, the
        paddle as a sphere; :func:`~vismanip.vision.self_filter.self_filter_mask`): a moving arm
        in view otherwise forms blobs of its own that merge with a cup passing near it. A blob
        next to removed pixels at its own depth is taken as cut and waits for the next frame
        (:func:`~vismanip.skills.intercept.perception.blob_is_whole`). ``intercept-two-frame``
        does not move before its second detection, so the filter never acts there.
    self_filter_padding_m : added to the links' and the paddle's radii, m (tracking error,
        depth noise).
    rgb_background : measure the blur's contrast against the first colour frame, the armed,
        empty scene that also starts the depth background (background subtraction, as the
        depth detection does; the arm does not move before the first detection). False:
        against the median colour around the object, which fails where the cup is seen across
        the floor's edge or the arm.
    """

    reaction_s: float = 0.1
    trajectory: Literal["sigmoid", "pass-through"] = "sigmoid"
    accel: Literal["limit", "arrive", "thesis"] = "limit"
    limit_fraction: float = 0.9
    range_margin_rad: float = 0.02
    area_range_mm2: tuple[float, float] = THESIS_AREA_RANGE_MM2
    background_margin_m: float = 0.10
    near_margin_m: float = 0.05
    border_px: int = 3
    max_lost_fraction: float = 0.1
    depth_from: Literal["median", "center"] = "median"
    depth_to_center_m: float | None = None
    gate_m: float = 0.35
    theta_mode: Literal["depth", "zero", "edges"] = "edges"
    sign_prior: Literal["volume", "none"] = "volume"
    replan_on_second_frame: bool = True
    check_sign_on_second_frame: bool = True
    second_frame_velocity: Literal["frames", "blur"] = "frames"
    min_depth_m: float | None = None
    max_depth_m: float | None = None
    exposure_s: float = KINECT_EXPOSURE_S
    depth_exposure_fraction: float | None = None
    nearest_reachable_target: bool = True
    rgb_background: bool = True
    self_filter: bool = True
    self_filter_padding_m: float = 0.03
    rendezvous: Literal["reaction", "earliest"] = "earliest"
    first_vz: Literal["zero", "volume"] = "zero"
    first_vz_max_mps: float = 6.0
    first_frame_axes: Literal["all", "measured"] = "measured"
    first_frame_min_depth_m: float = 0.6
    rendezvous_horizon_s: float = 0.35
    rendezvous_step_s: float = 0.005
    rendezvous_slack_s: float = 0.01

    def __post_init__(self) -> None:
        for name, allowed in _CHOICES.items():
            if getattr(self, name) not in allowed:
                options = " or ".join(", ".join(repr(x) for x in allowed).rsplit(", ", 1))
                raise ValueError(f"InterceptSkillConfig.{name}: expected {options}, got {getattr(self, name)!r}")
        if not 0.05 <= self.limit_fraction <= 1.0:
            raise ValueError(f"InterceptSkillConfig.limit_fraction: expected a value in [0.05, 1], got {self.limit_fraction!r}")
        if not 0 <= self.range_margin_rad < 0.2:
            raise ValueError(f"InterceptSkillConfig.range_margin_rad: expected a value in [0, 0.2) rad, got {self.range_margin_rad!r}")
        if not self.reaction_s > 0:
            raise ValueError(f"InterceptSkillConfig.reaction_s: expected a value > 0 s, got {self.reaction_s!r}")
        if not self.self_filter_padding_m >= 0:
            raise ValueError(f"InterceptSkillConfig.self_filter_padding_m: expected a value >= 0 m, got {self.self_filter_padding_m!r}")
        if not self.first_vz_max_mps > 0:
            raise ValueError(f"InterceptSkillConfig.first_vz_max_mps: expected a value > 0 m/s, got {self.first_vz_max_mps!r}")
        if not (self.rendezvous_horizon_s > 0 and self.rendezvous_step_s > 0 and self.rendezvous_slack_s >= 0):
            raise ValueError(
                "InterceptSkillConfig.rendezvous_horizon_s / rendezvous_step_s / rendezvous_slack_s: expected "
                f"> 0, > 0, >= 0 s, got {self.rendezvous_horizon_s!r}, {self.rendezvous_step_s!r}, {self.rendezvous_slack_s!r}"
            )

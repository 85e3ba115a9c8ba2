"""Props of the tossing lab (report 003): the target cup, ArUco markers as textures, a chessboard.

- :func:`cup_hook`: a plastic cup standing on the floor (or a table): a tapered thin wall of
  ``segments`` boxes (inner radius ``rim_radius_m`` at the rim, ``bottom_radius_m`` at the
  bottom, ``height_m`` tall), a bottom plate, and a flat ArUco tag standing off the wall on a
  thin panel (the report's "marker on the cup's side"). The cup is a mocap body: it does not
  move when hit, and an episode places it with :func:`set_cup_pose`. Its contacts with the ball
  take a restitution from :func:`restitution_solref`.
- :func:`base_marker_hook`: an ArUco tag lying flat beside the robot's base, on the base body,
  at a known pose ``T_base_marker`` (the report's "marker on the robot").
- :func:`chessboard_hook`: a chessboard texture on a thin mocap plate, for calibrating the
  lab's cameras from rendered views (:func:`chessboard_views`).

Textures: a 2-D texture on a box is drawn on each face with the face's own axes; on the +z
face its image's top row is at +y and its first column at -x, so a tag's OpenCV marker frame
(x right, y up, z out of the face) is the geom's frame. Markers are drawn by
:func:`vision.aruco.marker_image` with a one-cell white border.

Restitution: MuJoCo's soft contact is a damped spring in acceleration units (solref
``(-k, -b)``: stiffness and damping directly) that cannot pull; :func:`restitution_solref`
picks the damping ratio that gives the wanted coefficient of restitution for such a contact.
The frequency sets the contact's stiffness (and penetration); it must stay well below the
physics rate (w dt < 0.5). tests/sim/test_toss_scene.py measures the rebound of a dropped ball.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import mujoco
import numpy as np

from ..config import check_positive, check_range, check_vector
from ..errors import ConfigError
from ..spatial import R_to_quat_wxyz, make_T, rotz
from ..vision.aruco import marker_image, marker_texture_side_m
from .scene import CONTACT

__all__ = [
    "TossCupConfig",
    "MarkerConfig",
    "restitution_solref",
    "cup_hook",
    "base_marker_hook",
    "chessboard_hook",
    "set_cup_pose",
    "cup_geom_ids",
    "T_world_cup",
    "chessboard_views",
    "CUP_BODY",
    "CHESSBOARD_BODY",
]

CUP_BODY = "toss_cup"
CHESSBOARD_BODY = "chessboard"


def _restitution_of_damping(zeta: float) -> float:
    """Coefficient of restitution of a spring-dashpot contact that lets go when its force
    reaches zero (Schwager & Poeschel, Phys. Rev. E 75, 2007): ``e = exp(-zeta / s (pi -
    atan2(2 zeta s, 1 - 2 zeta^2)))``, ``s = sqrt(1 - zeta^2)``, for ``0 <= zeta < 1``."""
    s = math.sqrt(1.0 - zeta * zeta)
    return math.exp(-zeta / s * (math.pi - math.atan2(2.0 * zeta * s, 1.0 - 2.0 * zeta * zeta)))


def restitution_solref(restitution: float, natural_frequency_rad_s: float = 300.0) -> tuple[float, float]:
    """MuJoCo ``solref = (-k, -b)`` of a contact with the given coefficient of restitution.

    ``k = w^2``, ``b = 2 zeta w``. MuJoCo's contact cannot pull, so it ends when the spring-
    dashpot force reaches zero, before the spring is back at rest; the damping ratio comes from
    that model's restitution (:func:`_restitution_of_damping`, solved for ``zeta``), not from
    the linear oscillator's ``exp(-pi zeta / sqrt(1 - zeta^2))`` (which would give 0.48 for a
    requested 0.4; measured in the lab: tests/sim/test_toss_scene.py). Restitutions below
    about 0.14 (the critically damped contact's) give the critically damped contact.

    >>> k, b = restitution_solref(0.8, 500.0)
    >>> k, round(b, 2)
    (-250000.0, -74.36)
    >>> restitution_solref(0.1)  # below the critically damped contact's: zeta = 1
    (-90000.0, -600.0)
    """
    check_range("restitution", restitution, 0.0, 0.99)
    check_positive("natural_frequency_rad_s", natural_frequency_rad_s)
    w = float(natural_frequency_rad_s)
    zeta_max = 0.999
    if restitution <= _restitution_of_damping(zeta_max):
        zeta = 1.0
    else:
        lo, hi = 0.0, zeta_max  # e decreases monotonically with zeta
        for _ in range(80):
            mid = 0.5 * (lo + hi)
            if _restitution_of_damping(mid) > restitution:
                lo = mid
            else:
                hi = mid
        zeta = 0.5 * (lo + hi)
    return (-w * w, -2.0 * zeta * w)


@dataclass(frozen=True)
class MarkerConfig:
    """One ArUco tag: dictionary, id, side of the black square (m), white border (cells)."""

    dictionary: str = "DICT_4X4_50"
    id: int = 0
    length_m: float = 0.08
    border_cells: int = 1

    def __post_init__(self) -> None:
        check_positive("marker.length_m", self.length_m)
        if not isinstance(self.id, int) or self.id < 0:
            raise ConfigError(f"marker.id: expected an integer >= 0, got {self.id!r}")

    @property
    def texture_side_m(self) -> float:
        """Side of the whole tag with its white border, m."""
        return marker_texture_side_m(self.dictionary, self.length_m, self.border_cells)


@dataclass(frozen=True)
class TossCupConfig:
    """The target cup (a tapered plastic cup; defaults: 9 cm opening, 6 cm base, 12 cm tall).

    Attributes
    ----------
    rim_radius_m, bottom_radius_m : inner radius at the rim and at the bottom, m.
    height_m : from the floor to the rim, m.
    wall_m, bottom_m : wall and bottom thickness, m.
    segments : wall boxes around the circumference.
    restitution : ball-cup coefficient of restitution (a ping-pong ball on a thin plastic cup
        standing on a table; 0.9 on steel (ITTF drop test: 30.5 cm -> 23-25 cm), less on a
        cup that gives).
    contact_frequency_rad_s : natural frequency of the ball-cup contact spring, rad/s (500: a
        ball arriving at 3 m/s presses 6 mm into the cup).
    friction : ball-cup sliding friction.
    rgba : colour (a red cup: the colour detector's default).
    marker : the tag on the cup's side.
    marker_height_m : height of the tag's centre above the floor, m.
    marker_gap_m : gap between the wall (at the tag's height) and the panel's back face, m.
    panel_thickness_m : thickness of the panel holding the tag, m.
    """

    rim_radius_m: float = 0.045
    bottom_radius_m: float = 0.030
    height_m: float = 0.12
    wall_m: float = 0.003
    bottom_m: float = 0.004
    segments: int = 24
    restitution: float = 0.8
    contact_frequency_rad_s: float = 500.0
    friction: float = 0.4
    rgba: tuple[float, float, float, float] = (0.85, 0.08, 0.08, 1.0)
    marker: MarkerConfig = field(default_factory=lambda: MarkerConfig(id=1, length_m=0.05))
    marker_height_m: float = 0.065
    marker_gap_m: float = 0.001
    panel_thickness_m: float = 0.002

    def __post_init__(self) -> None:
        for name in ("rim_radius_m", "bottom_radius_m", "height_m", "wall_m", "bottom_m", "contact_frequency_rad_s",
                     "panel_thickness_m"):
            check_positive(f"cup.{name}", getattr(self, name))
        check_range("cup.restitution", self.restitution, 0.0, 0.99)
        check_range("cup.friction", self.friction, 0.0, 5.0)
        check_vector("cup.rgba", self.rgba, 4)
        if not isinstance(self.segments, int) or self.segments < 8:
            raise ConfigError(f"cup.segments: expected an integer >= 8, got {self.segments!r}")
        if self.bottom_radius_m > self.rim_radius_m:
            raise ConfigError(f"cup.bottom_radius_m: expected at most rim_radius_m {self.rim_radius_m}, got {self.bottom_radius_m}")
        side = self.marker.texture_side_m
        if not side / 2 < self.marker_height_m < self.height_m - side / 2 + 1e-9:
            raise ConfigError(
                f"cup.marker_height_m: the {side * 100:.1f} cm tag must fit on the {self.height_m * 100:.0f} cm cup, "
                f"got a centre at {self.marker_height_m} m"
            )
        if side >= 2 * self.outer_radius_at(self.marker_height_m):
            raise ConfigError(f"cup.marker.length_m: the tag ({side * 100:.1f} cm with border) is wider than the cup")

    def inner_radius_at(self, z: float) -> float:
        """Inner radius of the wall at height ``z`` above the floor, m (linear taper)."""
        zb = self.bottom_m
        f = (z - zb) / (self.height_m - zb)
        return self.bottom_radius_m + (self.rim_radius_m - self.bottom_radius_m) * f

    def outer_radius_at(self, z: float) -> float:
        """Outer radius at height ``z``, m."""
        return self.inner_radius_at(z) + self.wall_m / math.cos(self.taper_rad)

    @property
    def taper_rad(self) -> float:
        """Angle of the wall from the vertical, rad."""
        return math.atan2(self.rim_radius_m - self.bottom_radius_m, self.height_m - self.bottom_m)

    @property
    def marker_axis_offset_m(self) -> float:
        """Distance from the tag's printed face to the cup axis, m (report eq. 10's r for a tag
        standing off the wall). The panel stands vertical, clear of the tapered wall at its top
        edge (where the cup is widest behind it)."""
        top = self.marker_height_m + self.marker.texture_side_m / 2.0
        return self.outer_radius_at(top) + self.marker_gap_m + self.panel_thickness_m

    @property
    def T_cup_marker(self) -> np.ndarray:
        """(4, 4) pose of the tag's OpenCV marker frame in the cup frame (base centre, z up):
        the tag faces the cup's +x, its y axis up."""
        R = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # columns: x = +y_cup, y = +z_cup, z = +x_cup
        return make_T(R, [self.marker_axis_offset_m, 0.0, self.marker_height_m])


def _texture_material(spec: mujoco.MjSpec, name: str, image: np.ndarray, rgba=(1.0, 1.0, 1.0, 1.0)) -> str:
    """Add a 2-D RGB texture from a (H, W) grey uint8 image and a material using it."""
    img = np.asarray(image, dtype=np.uint8)
    tex = spec.add_texture()
    tex.name = name
    tex.type = mujoco.mjtTexture.mjTEXTURE_2D
    tex.width = int(img.shape[1])
    tex.height = int(img.shape[0])
    tex.nchannel = 3
    tex.data = np.repeat(img[:, :, None], 3, axis=2).tobytes()
    mat = spec.add_material()
    mat.name = name
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = name
    mat.rgba = list(rgba)
    mat.specular = 0.0
    mat.shininess = 0.0
    return name


def _marker_material(spec: mujoco.MjSpec, marker: MarkerConfig, name: str) -> str:
    from ..vision.aruco import get_dictionary

    cells = int(get_dictionary(marker.dictionary).markerSize) + 2 + 2 * marker.border_cells
    img = marker_image(marker.dictionary, marker.id, cells * 32, marker.border_cells)
    return _texture_material(spec, name, img)


def cup_hook(cup: TossCupConfig) -> Callable[[mujoco.MjSpec], None]:
    """Scene hook: the cup (module doc) as the mocap body :data:`CUP_BODY`, at the origin until
    :func:`set_cup_pose` moves it."""

    def hook(spec: mujoco.MjSpec) -> None:
        body = spec.worldbody.add_body()
        body.name = CUP_BODY
        body.mocap = True
        solref = restitution_solref(cup.restitution, cup.contact_frequency_rad_s)
        n = cup.segments
        beta = cup.taper_rad
        zb, H = cup.bottom_m, cup.height_m
        slant = (H - zb) / math.cos(beta)

        def add(name, size, T, rgba=cup.rgba, collide=True):
            g = body.add_geom()
            g.name = name
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            g.size = list(size)
            g.pos = T[:3, 3]
            g.quat = R_to_quat_wxyz(T[:3, :3])
            g.rgba = list(rgba)
            if collide:
                g.solref = list(solref)
                g.solimp = [0.99, 0.99, 0.001, 0.5, 2.0]
                g.friction = [cup.friction, 0.005, 0.0001]
                g.priority = 1
                g.condim = 3
                g.contype, g.conaffinity = CONTACT["static"]
            else:
                g.contype, g.conaffinity = CONTACT["none"]
            g.mass = 0.0
            return g

        # wall: box k's inner face is tangent to the inner cone along the azimuth phi_k; the
        # box is tilted outward by the taper. Its width covers the rim's polygon side (wider
        # than needed lower down, which overlaps the neighbours outside the inner surface).
        r_mid = 0.5 * (cup.rim_radius_m + cup.bottom_radius_m)
        half_w = (cup.rim_radius_m + cup.wall_m) * math.tan(math.pi / n) * 1.05
        for k in range(n):
            phi = 2.0 * math.pi * k / n
            R = rotz(phi) @ np.array(
                [[math.cos(beta), 0.0, math.sin(beta)], [0.0, 1.0, 0.0], [-math.sin(beta), 0.0, math.cos(beta)]]
            )  # local x: outward normal of the wall (tilted up by beta), z along the slant
            c_in = np.array([r_mid * math.cos(phi), r_mid * math.sin(phi), 0.5 * (zb + H)])
            c = c_in + R[:, 0] * (cup.wall_m / 2.0)
            add(f"toss_cup_wall{k}", [cup.wall_m / 2.0, half_w, slant / 2.0], make_T(R, c))
        # bottom: a square plate inscribed in the bottom circle (MuJoCo's sphere-box contact
        # gives the restitution the solref asks for), under a round visual disc
        hb = cup.bottom_radius_m * 0.7
        add("toss_cup_bottom", [hb, hb, zb / 2.0], make_T(t=[0.0, 0.0, zb / 2.0]))
        disc = body.add_geom()
        disc.name = "toss_cup_bottom_visual"
        disc.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        disc.size = [cup.bottom_radius_m + cup.wall_m, zb / 2.0 + 0.00025, 0.0]
        disc.pos = [0.0, 0.0, zb / 2.0]
        disc.rgba = list(cup.rgba)
        disc.contype, disc.conaffinity = CONTACT["none"]
        disc.mass = 0.0
        # the tag on its panel, facing the cup's +x
        mat = _marker_material(spec, cup.marker, "toss_cup_marker")
        side = cup.marker.texture_side_m
        T = cup.T_cup_marker
        T_panel = T @ make_T(t=[0.0, 0.0, -cup.panel_thickness_m / 2.0])
        g = add("toss_cup_marker", [side / 2.0, side / 2.0, cup.panel_thickness_m / 2.0], T_panel, rgba=(1, 1, 1, 1), collide=False)
        g.material = mat

    return hook


def base_marker_hook(marker: MarkerConfig, T_base_marker: np.ndarray, thickness_m: float = 0.002) -> Callable[[mujoco.MjSpec], None]:
    """Scene hook: a tag lying at ``T_base_marker`` (its OpenCV marker frame in the base frame;
    z out of the printed face) on the robot's base body."""
    T_bm = np.asarray(T_base_marker, dtype=float)
    if T_bm.shape != (4, 4):
        raise ValueError(f"base_marker_hook: T_base_marker must be (4, 4), got {T_bm.shape}")

    def hook(spec: mujoco.MjSpec) -> None:
        base = spec.body("base")
        if base is None:
            raise ValueError("base_marker_hook: the scene has no 'base' body")
        mat = _marker_material(spec, marker, "base_marker")
        side = marker.texture_side_m
        T = T_bm @ make_T(t=[0.0, 0.0, -thickness_m / 2.0])
        g = base.add_geom()
        g.name = "base_marker"
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [side / 2.0, side / 2.0, thickness_m / 2.0]
        g.pos = T[:3, 3]
        g.quat = R_to_quat_wxyz(T[:3, :3])
        g.material = mat
        g.rgba = [1.0, 1.0, 1.0, 1.0]
        g.contype, g.conaffinity = CONTACT["none"]
        g.mass = 0.0

    return hook


def chessboard_hook(board: tuple[int, int], square_m: float, square_px: int = 40) -> Callable[[mujoco.MjSpec], None]:
    """Scene hook: a printed chessboard with ``board`` = (cols, rows) inner corners and squares
    of ``square_m`` on a thin mocap plate :data:`CHESSBOARD_BODY` (far away until moved).

    The plate's frame is the board's: origin at the image centre, x right, y up, z out of the
    printed face.
    """
    from ..camera.calibration import chessboard_image

    cols, rows = board
    check_positive("square_m", square_m)

    def hook(spec: mujoco.MjSpec) -> None:
        img = chessboard_image((cols, rows), square_px, margin_squares=1.0)
        mat = _texture_material(spec, "chessboard", img)
        body = spec.worldbody.add_body()
        body.name = CHESSBOARD_BODY
        body.mocap = True
        body.pos = [0.0, 0.0, -10.0]
        h, w = img.shape[:2]
        g = body.add_geom()
        g.name = "chessboard"
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = [w / square_px * square_m / 2.0, h / square_px * square_m / 2.0, 0.001]
        g.pos = [0.0, 0.0, -0.001]
        g.material = mat
        g.rgba = [1.0, 1.0, 1.0, 1.0]
        g.contype, g.conaffinity = CONTACT["none"]
        g.mass = 0.0

    return hook


def _mocap_id(model: mujoco.MjModel, body: str) -> int:
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body)
    if bid < 0:
        raise ValueError(f"no body {body!r} in the scene")
    mid = int(model.body_mocapid[bid])
    if mid < 0:
        raise ValueError(f"body {body!r} is not a mocap body")
    return mid


def set_cup_pose(world, xy: Sequence[float], yaw_rad: float, z: float = 0.0) -> None:
    """Stand the cup with its base centre at ``(x, y, z)`` (world, m), turned by ``yaw_rad``
    about the vertical (its tag faces ``(cos yaw, sin yaw, 0)``)."""
    mid = _mocap_id(world.model, CUP_BODY)
    world.data.mocap_pos[mid] = [float(xy[0]), float(xy[1]), float(z)]
    world.data.mocap_quat[mid] = R_to_quat_wxyz(rotz(float(yaw_rad)))
    mujoco.mj_forward(world.model, world.data)


def T_world_cup(world) -> np.ndarray:
    """(4, 4) true pose of the cup frame (base centre, z up) in the world."""
    mid = _mocap_id(world.model, CUP_BODY)
    from ..spatial import quat_wxyz_to_R

    return make_T(quat_wxyz_to_R(world.data.mocap_quat[mid]), world.data.mocap_pos[mid])


def cup_geom_ids(model: mujoco.MjModel) -> set[int]:
    """Ids of the cup's colliding geoms (wall and bottom)."""
    bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, CUP_BODY)
    return {g for g in range(model.ngeom) if model.geom_bodyid[g] == bid and model.geom_contype[g] != 0}


def chessboard_views(world, camera: str, poses_world: Sequence[np.ndarray]) -> list[np.ndarray]:
    """Render ``camera`` (a world camera of ``world``) with the chessboard at each pose.

    Parameters
    ----------
    poses_world : (4, 4) poses of the board frame in the world.

    Returns
    -------
    RGB images (H, W, 3) uint8 (noise-free renders).
    """
    mid = _mocap_id(world.model, CHESSBOARD_BODY)
    cfg = world.cameras[camera].cfg
    out = []
    for T in poses_world:
        T = np.asarray(T, dtype=float)
        world.data.mocap_pos[mid] = T[:3, 3]
        world.data.mocap_quat[mid] = R_to_quat_wxyz(T[:3, :3])
        mujoco.mj_forward(world.model, world.data)
        rgb, _ = world.renderer.render(world.data, camera, cfg.width, cfg.height)
        out.append(rgb)
    world.data.mocap_pos[mid] = [0.0, 0.0, -10.0]
    mujoco.mj_forward(world.model, world.data)
    return out

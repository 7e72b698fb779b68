"""Pure-numpy geometry for the skeleton renderer: input checks, meshes, camera path.

Nothing here touches OpenGL, so the stick-figure strips and the tests can use it without
a GL platform. The OpenGL side (`skeleton_video.py`) turns these arrays into pyrender
primitives.

- `validate_joints(joints)`: (T, NUM_JOINTS, 3) finite metres, or InputError.
- `RenderConfig`: colours, sizes, camera and floor settings (frozen).
- `SkeletonGeometry`: ball-and-stick skeleton as ONE vertex array per frame: a sphere per
  joint and an open tube per bone, vectorised over joints/bones (the topology is built
  once; a frame only moves vertices), plus its flat ground shadow.
- `FloorImage`: the checker ground drawn per pixel with numpy for a fixed-orientation
  camera (with its depth, so the GL skeleton can be composited over it).
- `trail_ribbon`: the root's path as flat quads on the ground (drawn unlit).
- `follow_camera(joints, ...)`: a `CameraPath` that tracks the low-pass filtered root,
  from a fixed 3/4-front view, at a distance that keeps every joint in frame.
- `project_points`: pinhole projection matching pyrender's camera (for tests and strips).

Colours in `RenderConfig` are sRGB in [0, 1]. The skeleton is lit per vertex here
(`shade_vertices`: hemispheric ambient, one diffuse key light, a soft highlight, computed
in linear light) and OpenGL only interpolates the colours (pyrender's FLAT mode). On
llvmpipe pyrender's per-fragment PBR shader cost about twice the whole flat render.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from smoogpt.errors import InputError
from smoogpt.skeleton import FACE_JOINTS, FPS, JOINT_INDEX, JOINT_NAMES, NUM_JOINTS, PARENTS

# A render longer than this is almost surely a mistake (and would take many minutes).
MAX_SECONDS = 300
MAX_FRAMES = MAX_SECONDS * FPS
# Joint coordinates beyond this many metres from the origin are not a human motion.
MAX_COORDINATE_M = 1000.0

SIDE_CENTRE, SIDE_LEFT, SIDE_RIGHT = 0, 1, 2
JOINT_SIDES = np.array(
    [SIDE_LEFT if n.startswith("left_") else SIDE_RIGHT if n.startswith("right_") else SIDE_CENTRE
     for n in JOINT_NAMES],
    dtype=np.int64,
)
# Bone k runs from BONE_PARENTS[k] to BONE_CHILDREN[k]; it takes its child's side.
BONE_CHILDREN = np.array([j for j in range(NUM_JOINTS) if PARENTS[j] >= 0], dtype=np.int64)
BONE_PARENTS = np.array([PARENTS[j] for j in BONE_CHILDREN], dtype=np.int64)

UP = np.array([0.0, 1.0, 0.0])


def validate_joints(joints: object, name: str = "joints") -> np.ndarray:
    """Check a user-supplied joint array and return it as float64.

    Args:
        joints: array-like (T, NUM_JOINTS, 3), metres, Y up, SMPL joint order.
        name: what to call it in error messages.
    Returns:
        (T, NUM_JOINTS, 3) float64 copy.
    Raises:
        InputError: wrong type or shape, T < 1 or > MAX_FRAMES, NaN/inf, or coordinates
            beyond MAX_COORDINATE_M.
    """
    if isinstance(joints, np.ndarray) and not (
        np.issubdtype(joints.dtype, np.floating) or np.issubdtype(joints.dtype, np.integer)
    ):
        raise InputError(f"{name} must hold numbers; got dtype {joints.dtype}")
    try:
        array = np.array(joints, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name} must be a numeric array of shape (T, {NUM_JOINTS}, 3): {error}") from None
    if array.ndim != 3 or array.shape[1:] != (NUM_JOINTS, 3):
        raise InputError(f"{name} must have shape (T, {NUM_JOINTS}, 3); got {array.shape}")
    frames = array.shape[0]
    if frames < 1:
        raise InputError(f"{name} has no frames")
    if frames > MAX_FRAMES:
        raise InputError(
            f"{name} has {frames} frames; at most {MAX_FRAMES} ({MAX_SECONDS} s at {FPS} fps) can be rendered"
        )
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise InputError(f"{name} contains NaN or infinity (first at frame {bad[0]}, joint {JOINT_NAMES[bad[1]]})")
    if np.max(np.abs(array)) > MAX_COORDINATE_M:
        raise InputError(
            f"{name} has coordinates beyond {MAX_COORDINATE_M:g} m (max |value| {np.max(np.abs(array)):.3g}); "
            "joints must be in metres"
        )
    return array


def validate_size(size: object, multiple: int = 1) -> tuple[int, int]:
    """Check an image size (width, height) in pixels; video sizes need `multiple`=16."""
    try:
        width, height = (int(v) for v in size)  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise InputError(f"size must be (width, height) in pixels; got {size!r}") from None
    if not (64 <= width <= 3840 and 64 <= height <= 2160):
        raise InputError(f"size must be between 64x64 and 3840x2160 pixels; got {width}x{height}")
    if width % multiple or height % multiple:
        raise InputError(
            f"video size must be a multiple of {multiple} in both directions (H.264 macroblocks); "
            f"got {width}x{height}, e.g. use 640x480"
        )
    return width, height


def to_linear(srgb: tuple[float, ...] | np.ndarray) -> np.ndarray:
    """sRGB colour(s) in [0, 1] → linear light, in which `shade_vertices` computes lighting."""
    return np.power(np.clip(np.asarray(srgb, dtype=np.float64), 0.0, 1.0), 2.2)


@dataclass(frozen=True)
class RenderConfig:
    """How the skeleton video looks. Colours are sRGB floats in [0, 1]."""

    background: tuple[float, float, float] = (0.945, 0.947, 0.953)
    left_color: tuple[float, float, float] = (0.898, 0.408, 0.259)    # warm orange-red
    right_color: tuple[float, float, float] = (0.173, 0.482, 0.788)   # blue
    centre_color: tuple[float, float, float] = (0.310, 0.333, 0.369)  # slate: spine, head
    floor_light: tuple[float, float, float] = (0.895, 0.897, 0.905)
    floor_dark: tuple[float, float, float] = (0.810, 0.814, 0.828)
    shadow_color: tuple[float, float, float] = (0.560, 0.566, 0.590)
    trail_color: tuple[float, float, float] = (0.420, 0.560, 0.600)
    text_color: tuple[float, float, float] = (0.180, 0.190, 0.210)
    sky_ambient: float = 0.42       # ambient on up-facing surfaces (linear light)
    ground_ambient: float = 0.16    # ambient on down-facing surfaces
    key_light: float = 0.85         # diffuse strength of the key light
    specular: float = 0.16
    shininess: float = 14.0
    bone_radius: float = 0.021
    joint_radius: float = 0.030
    head_radius: float = 0.085
    # Triangles chosen for 512x384 (a joint ball is about 5 px across, the head 14): an
    # icosphere of 1 subdivision (80 faces) looks round at a joint, the head keeps 2 (320),
    # where 1 showed facets; 10 sides for a tube about 3 px wide. Two thirds of the earlier
    # triangles (22 spheres of 320, 14 sides), which llvmpipe sets up one by one.
    sphere_subdivisions: int = 1
    head_subdivisions: int = 2
    tube_sections: int = 10
    floor_height: float | None = 0.0  # None: the lowest joint over the clip
    tile_size: float = 0.5
    floor_fade: tuple[float, float] = (8.0, 22.0)  # checker fades into the background, metres from the eye
    trail_width: float = 0.03
    yfov_deg: float = 38.0
    elevation_deg: float = 14.0
    azimuth_deg: float = 35.0   # camera swings this far from the character's initial front
    follow_sigma_s: float = 0.6  # Gaussian low-pass of the root path the camera follows
    fill: float = 0.85           # the body uses at most this fraction of the half-fov
    min_distance: float = 3.3
    max_distance: float = 15.0
    znear: float = 0.05
    zfar: float = 80.0


def shade_vertices(positions: np.ndarray, normals: np.ndarray, albedo: np.ndarray, eye: np.ndarray,
                   light_dir: np.ndarray, config: RenderConfig) -> np.ndarray:
    """Per-vertex lighting: hemispheric ambient + Lambert key light + Blinn-Phong highlight.

    Args:
        positions, normals: (V, 3) world vertices and unit normals.
        albedo: (V, 3) linear base colours.
        eye: (3,) camera position; light_dir: (3,) unit vector towards the light.
    Returns:
        (V, 4) float32 sRGB colours with alpha 1, for pyrender's FLAT mode.
    """
    n = normals.astype(np.float32, copy=False)
    up = 0.5 * (n[:, 1] + 1.0)
    ambient = config.ground_ambient + (config.sky_ambient - config.ground_ambient) * up
    diffuse = config.key_light * np.maximum(n @ light_dir.astype(np.float32), 0.0)
    view = eye.astype(np.float32) - positions
    view /= np.linalg.norm(view, axis=1, keepdims=True) + 1e-9
    half = view + light_dir.astype(np.float32)
    half /= np.linalg.norm(half, axis=1, keepdims=True) + 1e-9
    highlight = config.specular * np.maximum(np.einsum("ij,ij->i", n, half), 0.0) ** config.shininess
    linear = albedo * (ambient + diffuse)[:, None] + highlight[:, None]
    out = np.empty((len(linear), 4), dtype=np.float32)
    out[:, :3] = np.power(np.clip(linear, 0.0, 1.0), 1.0 / 2.2)
    out[:, 3] = 1.0
    return out


def floor_height(joints: np.ndarray, config: RenderConfig) -> float:
    """Height of the ground plane for a clip (metres)."""
    return float(joints[..., 1].min()) if config.floor_height is None else float(config.floor_height)


def _unit_sphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=1.0)
    vertices = np.asarray(sphere.vertices, dtype=np.float64)
    vertices /= np.linalg.norm(vertices, axis=1, keepdims=True)
    return vertices, np.asarray(sphere.faces, dtype=np.int64)


def _double_sided(faces: np.ndarray) -> np.ndarray:
    """Faces plus their reverses, so flat ground pieces survive back-face culling either way."""
    return np.concatenate([faces, faces[:, ::-1]], axis=0)


class SkeletonGeometry:
    """Ball-and-stick skeleton geometry with fixed topology and per-frame vertices.

    Vertex layout: a sphere of `Vs` vertices for every joint but the head (in joint order,
    `ball_joints`), the head's finer sphere of `Vh`, then one open tube of 2·sections
    vertices per bone; `joint_vertices(j)` is joint j's slice. `faces` (F, 3), `albedo`
    (V, 3) linear RGB and the shadow's faces/colours never change; `surface(frame)` and
    `shadow(frame, y)` return the moving vertices.
    """

    def __init__(self, config: RenderConfig):
        self.config = config
        head = JOINT_INDEX["head"]
        sphere, sphere_faces = _unit_sphere(config.sphere_subdivisions)
        head_sphere, head_faces = _unit_sphere(config.head_subdivisions)
        self._sphere = sphere                                     # (Vs, 3)
        self._head_sphere = head_sphere                           # (Vh, 3)
        self._head = head
        self.ball_joints = np.array([j for j in range(NUM_JOINTS) if j != head], dtype=np.int64)
        vs, vh = len(sphere), len(head_sphere)
        radii = np.full(NUM_JOINTS, config.joint_radius)
        radii[head] = config.head_radius
        self._radii = radii
        self._ball_radii = radii[self.ball_joints]
        self._ball_vertices = len(self.ball_joints) * vs
        self.tube_offset = self._ball_vertices + vh

        sections = config.tube_sections
        angles = np.linspace(0.0, 2.0 * math.pi, sections, endpoint=False)
        self._ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (S, 2)
        k = np.arange(sections)
        k1 = (k + 1) % sections
        # Ring 0 (parent end) is vertices 0..S-1, ring 1 (child end) S..2S-1; CCW seen from outside.
        tube_faces = np.concatenate([np.stack([k, k1, sections + k1], 1),
                                     np.stack([k, sections + k1, sections + k], 1)])

        bones = len(BONE_CHILDREN)
        sphere_block = sphere_faces[None] + (np.arange(len(self.ball_joints)) * vs)[:, None, None]
        tube_block = tube_faces[None] + (self.tube_offset + np.arange(bones) * 2 * sections)[:, None, None]
        self.faces = np.concatenate([sphere_block.reshape(-1, 3), head_faces + self._ball_vertices,
                                     tube_block.reshape(-1, 3)]).astype(np.uint32)

        side_colors = to_linear(np.array([config.centre_color, config.left_color, config.right_color]))
        joint_rgb = np.concatenate([np.repeat(side_colors[JOINT_SIDES[self.ball_joints]], vs, axis=0),
                                    np.repeat(side_colors[JOINT_SIDES[[head]]], vh, axis=0)])
        bone_rgb = np.repeat(side_colors[JOINT_SIDES[BONE_CHILDREN]], 2 * sections, axis=0)
        self.albedo = np.concatenate([joint_rgb, bone_rgb]).astype(np.float32)
        self.num_vertices = len(self.albedo)

        # Shadow: a disc per joint (centre + rim fan) and a quad per bone, straight below.
        rim = 16
        theta = np.linspace(0.0, 2.0 * math.pi, rim, endpoint=False)
        self._disc = np.concatenate([[[0.0, 0.0]], np.stack([np.cos(theta), np.sin(theta)], 1)])  # (rim+1, 2)
        r = np.arange(rim)
        disc_faces = np.stack([np.zeros(rim, dtype=np.int64), 1 + r, 1 + (r + 1) % rim], 1)
        disc_block = disc_faces[None] + (np.arange(NUM_JOINTS) * (rim + 1))[:, None, None]
        quad_faces = np.array([[0, 1, 2], [0, 2, 3]])
        quad_block = quad_faces[None] + (NUM_JOINTS * (rim + 1) + np.arange(bones) * 4)[:, None, None]
        flat = np.concatenate([disc_block.reshape(-1, 3), quad_block.reshape(-1, 3)])
        self.shadow_faces = _double_sided(flat).astype(np.uint32)
        self.shadow_num_vertices = NUM_JOINTS * (rim + 1) + bones * 4
        self.shadow_colors = np.tile(np.append(config.shadow_color, 1.0),
                                     (self.shadow_num_vertices, 1)).astype(np.float32)  # sRGB (FLAT mode)

    def surface(self, frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vertices and normals of one pose.

        Args:
            frame: (NUM_JOINTS, 3) joint positions.
        Returns:
            positions (V, 3) float32, normals (V, 3) float32.
        """
        cfg = self.config
        balls = frame[self.ball_joints, None, :] + self._ball_radii[:, None, None] * self._sphere[None]
        head = frame[self._head] + self.config.head_radius * self._head_sphere
        sphere_pos = np.concatenate([balls.reshape(-1, 3), head])
        sphere_nrm = np.concatenate([np.broadcast_to(self._sphere[None], balls.shape).reshape(-1, 3),
                                     self._head_sphere])

        start, end = frame[BONE_PARENTS], frame[BONE_CHILDREN]
        axis = end - start
        length = np.linalg.norm(axis, axis=1)
        w = np.where(length[:, None] > 1e-9, axis / np.maximum(length, 1e-9)[:, None], UP)
        helper = np.where(np.abs(w[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
        u = np.cross(w, helper)
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        v = np.cross(w, u)
        radial = self._ring[None, :, 0, None] * u[:, None] + self._ring[None, :, 1, None] * v[:, None]  # (B,S,3)
        ring0 = start[:, None] + cfg.bone_radius * radial
        ring1 = ring0 + axis[:, None]
        tube_pos = np.concatenate([ring0, ring1], axis=1)
        tube_nrm = np.concatenate([radial, radial], axis=1)

        positions = np.concatenate([sphere_pos.reshape(-1, 3), tube_pos.reshape(-1, 3)])
        normals = np.concatenate([sphere_nrm.reshape(-1, 3), tube_nrm.reshape(-1, 3)])
        return positions.astype(np.float32), normals.astype(np.float32)

    def joint_vertices(self, joint: int) -> slice:
        """The slice of `surface()`'s vertices that make joint `joint`'s sphere."""
        if joint == self._head:
            return slice(self._ball_vertices, self.tube_offset)
        k = int(np.searchsorted(self.ball_joints, joint))
        vs = len(self._sphere)
        return slice(k * vs, (k + 1) * vs)

    def shadow(self, frame: np.ndarray, ground_y: float) -> np.ndarray:
        """Flat shadow of one pose projected straight down onto y = ground_y.

        Returns:
            positions (shadow_num_vertices, 3) float32.
        """
        xz = frame[:, [0, 2]]
        discs = xz[:, None, :] + self._radii[:, None, None] * self._disc[None]          # (J, rim+1, 2)
        a, b = xz[BONE_PARENTS], xz[BONE_CHILDREN]
        d = b - a
        n = np.linalg.norm(d, axis=1, keepdims=True)
        perp = np.where(n > 1e-9, np.stack([-d[:, 1], d[:, 0]], 1) / np.maximum(n, 1e-9), 0.0)
        perp *= self.config.bone_radius
        quads = np.stack([a - perp, a + perp, b + perp, b - perp], axis=1)               # (B, 4, 2)
        flat = np.concatenate([discs.reshape(-1, 2), quads.reshape(-1, 2)])
        out = np.empty((len(flat), 3), dtype=np.float32)
        out[:, 0], out[:, 1], out[:, 2] = flat[:, 0], ground_y, flat[:, 1]
        return out


FIXED = 1 << 12     # fixed-point steps per floor tile in FloorImage
DARK_LEVELS = 32    # tile contrast is ~25 grey levels, so 32 steps show no banding
FADE_LEVELS = 64


class FloorImage:
    """The checker ground as seen by one `CameraPath`, drawn per pixel with numpy.

    The camera keeps one orientation and one height for a whole clip, so every pixel's
    ray meets the ground at a fixed offset from the eye and a fixed depth; only the eye's
    (x, z) moves. Per frame the checker is then a few array operations, box-filtered
    analytically over each pixel's footprint (no aliasing near the horizon) and faded
    into the background with distance. This replaced an OpenGL floor that took about half
    of each frame's rasterisation time on llvmpipe. The tiles are fixed to the world, so
    foot sliding shows against them.
    """

    def __init__(self, camera: "CameraPath", ground: float, size: tuple[int, int], config: RenderConfig):
        width, height = size
        f = (height / 2.0) / math.tan(camera.yfov / 2.0)
        cols = (np.arange(width, dtype=np.float64) + 0.5 - width / 2.0) / f
        rows = (height / 2.0 - (np.arange(height, dtype=np.float64) + 0.5)) / f
        x_cam, y_cam = np.meshgrid(cols, rows)
        # Ray directions with camera-space z = -1, so the ray parameter IS the linear depth.
        rays = np.stack([x_cam, y_cam, -np.ones_like(x_cam)], axis=-1) @ camera.rotation.T
        eye_height = float(camera.eye[0, 1]) - ground
        down = -rays[..., 1]
        hits = down > 1e-9
        depth = np.where(hits, eye_height / np.where(hits, down, 1.0), np.inf)
        self.depth = depth.astype(np.float32)                               # (H, W)
        hit_depth = np.where(hits, depth, 0.0)
        dx = hit_depth * rays[..., 0] / config.tile_size      # ground offset from the eye, tile units
        dz = hit_depth * rays[..., 2] / config.tile_size
        # Footprint of a pixel in tile units (at least a tiny width, to keep the filter defined).
        wx = np.maximum(np.hypot(*np.gradient(dx)), 1e-3)
        wz = np.maximum(np.hypot(*np.gradient(dz)), 1e-3)
        # The filtered wave needs the triangle wave at u ± w/2. In fixed point (FIXED units
        # per tile) "mod 2 tiles" is a bitwise AND, and values reduced mod 2 tiles fit in
        # int16, whose array operations are several times faster than float or int32 ones.
        def fixed_mod(u: np.ndarray) -> np.ndarray:
            return np.mod(np.round(u * FIXED).astype(np.int64), 2 * FIXED).astype(np.int16)

        self._x_hi, self._x_lo = fixed_mod(dx + 0.5 * wx), fixed_mod(dx - 0.5 * wx)
        self._z_hi, self._z_lo = fixed_mod(dz + 0.5 * wz), fixed_mod(dz - 0.5 * wz)
        self._x_gain = (1.0 / (wx * FIXED)).astype(np.float32)
        self._z_gain = (1.0 / (wz * FIXED)).astype(np.float32)
        near, far = config.floor_fade
        distance = np.hypot(dx, dz) * config.tile_size
        fade = np.clip((distance - near) / (far - near), 0.0, 1.0)
        fade = np.where(hits, fade * fade * (3.0 - 2.0 * fade), 1.0)
        # Colours come from a lookup table over (fade, dark fraction) levels: a gather of
        # RGB triples is cheaper than per-channel float arithmetic on every pixel.
        levels_fade = np.linspace(0.0, 1.0, FADE_LEVELS)[:, None, None]
        levels_dark = np.linspace(0.0, 1.0, DARK_LEVELS)[None, :, None]
        light, dark = np.asarray(config.floor_light), np.asarray(config.floor_dark)
        tile_rgb = light + levels_dark * (dark - light)
        rgb = tile_rgb * (1.0 - levels_fade) + np.asarray(config.background) * levels_fade
        rgb8 = np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint32).reshape(-1, 3)
        self._lut = rgb8.astype(np.uint8).view("V3").ravel()   # one 3-byte RGB item per level pair
        self._fade_index = (np.round(fade * (FADE_LEVELS - 1)).astype(np.int32) * DARK_LEVELS)
        self._tile = config.tile_size
        # Rows where the checker has faded into the background entirely (towards the horizon and
        # above it) are the same every frame: `image` draws only the band of rows between.
        faded = (FADE_LEVELS - 1) * DARK_LEVELS
        live = np.flatnonzero((self._fade_index != faded).any(axis=1))
        self._rows = slice(int(live[0]), int(live[-1]) + 1) if len(live) else slice(0, 0)
        self._background = self._lut[faded]   # every dark level at full fade is the background colour
        band = self._rows
        self._band = tuple(np.ascontiguousarray(a[band]) for a in (self._x_hi, self._x_lo, self._x_gain,
                                                                   self._z_hi, self._z_lo, self._z_gain))
        self._band_fade_index = np.ascontiguousarray(self._fade_index[band])
        # Scratch buffers reused every frame: fresh megabyte-sized temporaries cost page faults.
        self._int_a = np.empty_like(self._x_hi)
        self._int_b = np.empty_like(self._x_hi)
        self._wave_x = np.empty(self._x_hi.shape, dtype=np.float32)
        self._wave_z = np.empty(self._x_hi.shape, dtype=np.float32)

    def _filtered_wave(self, hi: np.ndarray, lo: np.ndarray, gain: np.ndarray, shift: int, out: np.ndarray) -> None:
        """Box-filtered ±1 square wave (+1 on even tiles) into `out`: (T(u+w/2) - T(u-w/2)) / w.

        T(u) = 1 - |(u mod 2) - 1| is the square wave's antiderivative (a triangle wave),
        evaluated in fixed point; T(hi) - T(lo) = |lo'| - |hi'| with x' = (x mod 2) - 1.
        """
        mask, one = np.int16(2 * FIXED - 1), np.int16(FIXED)
        shift = np.int16(shift % (2 * FIXED))   # hi, lo and shift < 2·FIXED: their sum fits in int16
        # The scratch buffers' first hi.size items (the whole frame, or image()'s band of rows).
        a = self._int_a.reshape(-1)[: hi.size].reshape(hi.shape)
        b = self._int_b.reshape(-1)[: hi.size].reshape(hi.shape)
        np.add(hi, shift, out=a)
        np.bitwise_and(a, mask, out=a)
        np.subtract(a, one, out=a)
        np.abs(a, out=a)
        np.add(lo, shift, out=b)
        np.bitwise_and(b, mask, out=b)
        np.subtract(b, one, out=b)
        np.abs(b, out=b)
        np.subtract(b, a, out=a)
        np.multiply(a, gain, out=out, dtype=np.float32)

    def _dark(self, eye: np.ndarray, tables: tuple, wave_x: np.ndarray, wave_z: np.ndarray) -> np.ndarray:
        sx = int(round(float(eye[0]) / self._tile * FIXED))
        sz = int(round(float(eye[2]) / self._tile * FIXED))
        x_hi, x_lo, x_gain, z_hi, z_lo, z_gain = tables
        self._filtered_wave(x_hi, x_lo, x_gain, sx, wave_x)
        self._filtered_wave(z_hi, z_lo, z_gain, sz, wave_z)
        out = wave_x
        out *= wave_z
        out *= np.float32(-0.5)
        out += np.float32(0.5)
        return out

    def dark_fraction(self, eye: np.ndarray) -> np.ndarray:
        """How much of each pixel's footprint lies on dark tiles: (H, W) float32 in [0, 1].

        The result lives in a scratch buffer that the next call overwrites.
        """
        return self._dark(eye, (self._x_hi, self._x_lo, self._x_gain, self._z_hi, self._z_lo, self._z_gain),
                          self._wave_x, self._wave_z)

    def image(self, eye: np.ndarray) -> np.ndarray:
        """The floor for an eye at `eye` (3,): a new (H, W, 3) uint8 RGB image."""
        height, width = self._fade_index.shape
        packed = np.empty((height, width), dtype=self._lut.dtype)
        rows = self._rows
        packed[: rows.start] = self._background
        packed[rows.stop:] = self._background
        band_shape = self._band_fade_index.shape
        if band_shape[0]:
            size = band_shape[0] * band_shape[1]
            wave_x = self._wave_x.reshape(-1)[:size].reshape(band_shape)
            wave_z = self._wave_z.reshape(-1)[:size].reshape(band_shape)
            dark = self._dark(eye, self._band, wave_x, wave_z)
            dark *= np.float32(DARK_LEVELS - 1)
            dark += np.float32(0.5)
            index = dark.astype(np.int32)
            index += self._band_fade_index
            np.take(self._lut, index, out=packed[rows])   # gathering whole RGB triples beats per-channel work
        return packed.view(np.uint8).reshape(packed.shape + (3,))


def trail_ribbon(root_xz: np.ndarray, ground_y: float, config: RenderConfig) -> tuple[np.ndarray, np.ndarray]:
    """Quads along the root's ground path; segment k (frames k→k+1) is vertices 4k..4k+3.

    Args:
        root_xz: (T, 2) root positions on the ground, T ≥ 2.
        ground_y: height of the ribbon.
    Returns:
        positions (4·(T-1), 3) float32, and one-sided faces (2·(T-1), 3) uint32 with
        segment k at rows 2k, 2k+1; `trail_faces` selects the first segments.
    """
    a, b = root_xz[:-1], root_xz[1:]
    d = b - a
    n = np.linalg.norm(d, axis=1, keepdims=True)
    unit = np.where(n > 1e-9, d / np.maximum(n, 1e-9), 0.0)
    perp = np.stack([-unit[:, 1], unit[:, 0]], 1) * (config.trail_width / 2.0)
    # Extend each quad a little along the path so consecutive quads overlap at turns.
    along = unit * (config.trail_width / 2.0)
    quads = np.stack([a - perp - along, a + perp - along, b + perp + along, b - perp + along], axis=1)
    flat = quads.reshape(-1, 2)
    positions = np.empty((len(flat), 3), dtype=np.float32)
    positions[:, 0], positions[:, 1], positions[:, 2] = flat[:, 0], ground_y, flat[:, 1]
    base = (np.arange(len(a)) * 4)[:, None]
    one_side = np.stack([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3)
    return positions, one_side.astype(np.uint32)


def trail_faces(one_side: np.ndarray, segments: int) -> np.ndarray:
    """Double-sided faces of the first `segments` trail quads."""
    return _double_sided(one_side[: 2 * segments])


@dataclass(frozen=True)
class CameraPath:
    """A camera per frame: `eye`, `target` (T, 3), ONE orientation for the clip.

    The orientation never changes (only the eye translates), which keeps the view calm and
    lets `FloorImage` precompute the ground.
    """

    eye: np.ndarray
    target: np.ndarray
    rotation: np.ndarray  # (3, 3) camera-to-world; columns: right, up, back (looks down -back)
    yfov: float           # radians
    aspect: float         # width / height
    distance: float

    def pose(self, t: int) -> np.ndarray:
        """Camera-to-world (4, 4) for frame t (OpenGL convention: looks down -Z, +Y up)."""
        pose = np.eye(4)
        pose[:3, :3] = self.rotation
        pose[:3, 3] = self.eye[t]
        return pose


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = UP) -> np.ndarray:
    """Camera-to-world pose looking from `eye` at `target` (OpenGL axes)."""
    z = np.asarray(eye, dtype=np.float64) - np.asarray(target, dtype=np.float64)
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, y, z, eye
    return pose


def initial_facing(joints: np.ndarray, fps: float = FPS) -> np.ndarray:
    """Unit horizontal direction the character faces over its first second (default +Z)."""
    head = joints[: max(1, int(round(fps)))]
    across = (head[:, FACE_JOINTS["l_hip"]] - head[:, FACE_JOINTS["r_hip"]]
              + head[:, FACE_JOINTS["l_shoulder"]] - head[:, FACE_JOINTS["r_shoulder"]]).mean(axis=0)
    forward = np.cross(across, UP)
    forward[1] = 0.0
    norm = np.linalg.norm(forward)
    return forward / norm if norm > 1e-6 else np.array([0.0, 0.0, 1.0])


def smoothed_root(joints: np.ndarray, fps: float, config: RenderConfig) -> np.ndarray:
    """Root XZ low-pass filtered (zero-phase Gaussian, so the camera neither lags nor leads).

    The ends are padded by point reflection (x(-k) = 2·x(0) - x(k)), which continues a
    straight walk exactly, so the camera keeps up at the first and last frames too.

    Returns:
        (T, 2) float64.
    """
    root = joints[:, 0, [0, 2]].astype(np.float64)
    sigma = config.follow_sigma_s * fps
    frames = len(root)
    if frames < 2 or sigma <= 0:
        return root.copy()
    pad = int(min(frames - 1, math.ceil(4.0 * sigma)))
    head = 2.0 * root[0] - root[pad:0:-1]
    tail = 2.0 * root[-1] - root[-2:-pad - 2:-1]
    padded = np.concatenate([head, root, tail])
    return gaussian_filter1d(padded, sigma=sigma, axis=0, mode="nearest")[pad: pad + frames]


def follow_camera(joints: np.ndarray, size: tuple[int, int], fps: float = FPS,
                  config: RenderConfig = RenderConfig(), distance: float | None = None) -> CameraPath:
    """A camera that follows the smoothed root from the character's front-left.

    Args:
        joints: (T, NUM_JOINTS, 3) validated joints.
        size: (width, height) of the image.
        distance: fixed eye-target distance; None fits it to this clip (`fit_distance`).
    """
    width, height = size
    aspect = width / height
    yfov = math.radians(config.yfov_deg)
    ground = floor_height(joints, config)
    mid = 0.5 * (joints[..., 1].max(axis=1) + joints[..., 1].min(axis=1))
    target_y = float(np.median(mid))
    # Never aim below a standing pelvis height, so a lying pose still shows the floor around it.
    target_y = max(target_y, ground + 0.55)
    xz = smoothed_root(joints, fps, config)
    target = np.stack([xz[:, 0], np.full(len(xz), target_y), xz[:, 1]], axis=1)

    facing = initial_facing(joints, fps)
    a = math.radians(config.azimuth_deg)
    horizontal = np.array([facing[0] * math.cos(a) + facing[2] * math.sin(a), 0.0,
                           facing[2] * math.cos(a) - facing[0] * math.sin(a)])
    e = math.radians(config.elevation_deg)
    back = horizontal * math.cos(e) + UP * math.sin(e)
    if distance is None:
        distance = fit_distance(joints, target, back, yfov, aspect, config)
    eye = target + distance * back[None]
    rotation = look_at(eye[0], target[0])[:3, :3]
    return CameraPath(eye=eye, target=target, rotation=rotation, yfov=yfov, aspect=aspect, distance=float(distance))


def fit_distance(joints: np.ndarray, target: np.ndarray, back: np.ndarray, yfov: float, aspect: float,
                 config: RenderConfig) -> float:
    """Smallest eye-target distance (≥ min_distance) keeping all joints inside `fill` of the view."""
    z = back / np.linalg.norm(back)
    x = np.cross(UP, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    offsets = joints - target[:, None, :]
    margin = config.head_radius
    xc = np.abs(offsets @ x) + margin
    yc = np.abs(offsets @ y) + margin
    zc = offsets @ z
    ty = math.tan(yfov / 2.0) * config.fill
    tx = ty * aspect
    needed = np.maximum(zc + xc / tx, zc + yc / ty).max()
    return float(np.clip(needed, config.min_distance, config.max_distance))


def project_points(points: np.ndarray, camera: CameraPath, t: int, size: tuple[int, int]) -> np.ndarray:
    """Pixel coordinates (column, row) of world points seen by frame t's camera.

    Args:
        points: (N, 3) world positions.
    Returns:
        (N, 2) float64; rows grow downwards like image arrays.
    """
    width, height = size
    pose = camera.pose(t)
    local = (np.asarray(points, dtype=np.float64) - pose[:3, 3]) @ pose[:3, :3]   # camera coords
    depth = -local[:, 2]
    f = (height / 2.0) / math.tan(camera.yfov / 2.0)
    col = width / 2.0 + f * local[:, 0] / depth
    row = height / 2.0 - f * local[:, 1] / depth
    return np.stack([col, row], axis=1)

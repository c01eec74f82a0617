"""What the 3D view shows: a recording's trajectory coloured by speed and the vehicle model.

World axes are local ENU (x east, y north, z up, metres about the first fix); the model's
axes are the body axes (X forward, Y left, Z up). Attitude arrives as people read it
(fusion/columns.py: roll right side down, pitch nose up, heading clockwise from true north)
and is turned into the body-to-ENU rotation here, so the view never sees the paper's N-W-T.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
import viser
from scipy.spatial.transform import Rotation

# Matplotlib's viridis at 9 stops (perceptually uniform, readable by colour-blind people).
_VIRIDIS = np.array(
    [
        [68, 1, 84],
        [71, 44, 122],
        [59, 81, 139],
        [44, 113, 142],
        [33, 144, 141],
        [39, 173, 129],
        [92, 200, 99],
        [170, 220, 50],
        [253, 231, 37],
    ],
    dtype=np.float64,
)

TRAJECTORY_MAX_SEGMENTS = 20_000  # a 4.5 h dump at 5 Hz is 81k samples; the view needs fewer
VIEW_FROM = np.array([-0.15, -0.8, 0.58]) / np.linalg.norm([-0.15, -0.8, 0.58])  # the first view: from the south, above
FOCUS_DISTANCE_MODEL_LENGTHS = 4.0  # an event's replay: the camera this far from the box (a quarter of the view)


def speed_colors(speed_mps: np.ndarray, vmin: float, vmax: float) -> np.ndarray:
    """uint8 RGB per speed on the viridis scale between vmin and vmax (NaN -> grey)."""
    span = vmax - vmin if vmax > vmin else 1.0
    speed = np.asarray(speed_mps, dtype=np.float64)
    u = np.clip(np.nan_to_num((speed - vmin) / span, nan=0.0), 0.0, 1.0)
    pos = u * (len(_VIRIDIS) - 1)
    lo = np.floor(pos).astype(int).clip(0, len(_VIRIDIS) - 2)
    frac = (pos - lo)[:, None]
    rgb = _VIRIDIS[lo] * (1 - frac) + _VIRIDIS[lo + 1] * frac
    rgb[~np.isfinite(speed)] = (150, 150, 150)
    return rgb.round().astype(np.uint8)


def body_to_enu(roll_deg: np.ndarray, pitch_deg: np.ndarray, heading_deg: np.ndarray) -> Rotation:
    """Rotations taking body (X fwd, Y left, Z up) vectors into ENU.

    Yaw about up is 90 deg - heading (heading is clockwise from north, ENU yaw counter-
    clockwise from east); nose-up pitch turns X toward +Z, which is a negative turn about
    Y; right-side-down roll lifts +Y (left), a positive turn about X.
    """
    yaw = np.radians(90.0 - np.asarray(heading_deg, dtype=np.float64))
    pitch = -np.radians(np.asarray(pitch_deg, dtype=np.float64))
    roll = np.radians(np.asarray(roll_deg, dtype=np.float64))
    return Rotation.from_euler("ZYX", np.column_stack([yaw, pitch, roll]))


def _fill_nan(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Linear fill of NaNs (ends held), so gaps in a fused column don't break the pose."""
    y = np.asarray(y, dtype=np.float64)
    good = np.isfinite(y)
    if good.all():
        return y
    if not good.any():
        return np.zeros_like(y)
    return np.interp(t, t[good], y[good])


def _fill_nan_angle(t: np.ndarray, deg: np.ndarray) -> np.ndarray:
    """Like _fill_nan but across the 0/360 wrap."""
    deg = np.asarray(deg, dtype=np.float64)
    good = np.isfinite(deg)
    if good.all() or not good.any():
        return _fill_nan(t, deg)
    unwrapped = np.degrees(np.unwrap(np.radians(deg[good])))
    return np.interp(t, t[good], unwrapped)


@dataclass
class Track:
    """The fused columns the 3D view needs, one row per sample (names from fusion/columns.py)."""

    t_s: np.ndarray
    east_m: np.ndarray
    north_m: np.ndarray
    up_m: np.ndarray
    speed_mps: np.ndarray
    roll_deg: np.ndarray
    pitch_deg: np.ndarray
    heading_deg: np.ndarray
    title: str = ""
    rest_rings: list[tuple[float, float, float, float]] = field(default_factory=list)  # hold_at_rest's

    def __post_init__(self) -> None:
        order = np.argsort(np.asarray(self.t_s, dtype=np.float64), kind="stable")
        t = np.asarray(self.t_s, dtype=np.float64)[order]
        keep = np.concatenate([[True], np.diff(t) > 0])  # Slerp needs strictly increasing times
        idx = order[keep]
        self.t_s = t[keep]
        for name in ("east_m", "north_m", "up_m", "speed_mps"):
            setattr(self, name, _fill_nan(self.t_s, np.asarray(getattr(self, name))[idx]))
        self.roll_deg = _fill_nan(self.t_s, np.asarray(self.roll_deg)[idx])
        self.pitch_deg = _fill_nan(self.t_s, np.asarray(self.pitch_deg)[idx])
        self.heading_deg = _fill_nan_angle(self.t_s, np.asarray(self.heading_deg)[idx])
        if len(self.t_s) == 0:
            raise ValueError("a track needs at least one sample")

    def gaps(self, factor: float = 1.5) -> list[tuple[float, float]]:
        """Stretches with no samples: steps longer than `factor` sample periods (lost records)."""
        if len(self.t_s) < 3:
            return []
        dt = np.diff(self.t_s)
        period = float(np.median(dt))
        idx = np.flatnonzero(dt > factor * period)
        return [(float(self.t_s[i]), float(self.t_s[i + 1])) for i in idx]

    @property
    def positions(self) -> np.ndarray:
        return np.column_stack([self.east_m, self.north_m, self.up_m])

    def pose_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(position ENU m, wxyz) at time t_s, interpolated; clamped to the track's span."""
        t = float(np.clip(t_s, self.t_s[0], self.t_s[-1]))
        position = np.array(
            [
                np.interp(t, self.t_s, self.east_m),
                np.interp(t, self.t_s, self.north_m),
                np.interp(t, self.t_s, self.up_m),
            ]
        )
        # Only the two samples around t are turned into rotations: a 4.5 h track opens at once.
        i = int(np.clip(np.searchsorted(self.t_s, t, side="right") - 1, 0, len(self.t_s) - 1))
        j = min(i + 1, len(self.t_s) - 1)
        span = self.t_s[j] - self.t_s[i]
        frac = (t - self.t_s[i]) / span if span > 0 else 0.0
        q0, q1 = body_to_enu(self.roll_deg[[i, j]], self.pitch_deg[[i, j]], self.heading_deg[[i, j]]).as_quat()
        x, y, z, w = _slerp(q0, q1, frac)
        return position, np.array([w, x, y, z])


def _slerp(q0: np.ndarray, q1: np.ndarray, frac: float) -> np.ndarray:
    """Spherical interpolation between unit quaternions, the short way round."""
    dot = float(np.dot(q0, q1))
    if dot < 0.0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + frac * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(dot)
    return (np.sin((1 - frac) * theta) * q0 + np.sin(frac * theta) * q1) / np.sin(theta)


EARTH_RADIUS_M = 6_371_008.8  # IUGG mean radius, the one the stops' fixes are averaged with (usecases/trips.py)


def hold_at_rest(series: dict, stops: list[dict]) -> tuple[dict, list[tuple[float, float, float, float]]]:
    """Where the box stood still, its one averaged position instead of the GPS noise: the
    samples of `series` (t_s, east_m, north_m, up_m, lat_deg, lon_deg) inside each stop
    (`from_s`, `to_s`, `mean_lat_deg`, `mean_lon_deg`, `spread_m`) are put at the stop's mean,
    placed in the track's east/north through a sample inside it (a local tangent plane: well
    under a millimetre off over a stop's metres); up is their mean. Returns the new east_m,
    north_m, up_m and a ring (east, north, up, radius = the spread, m) per stop placed."""
    t = np.asarray(series["t_s"], dtype=np.float64)
    east, north, up = (np.array(series[k], dtype=np.float64) for k in ("east_m", "north_m", "up_m"))
    lat, lon = (np.asarray(series[k], dtype=np.float64) for k in ("lat_deg", "lon_deg"))
    rings = []
    for stop in stops:
        inside = (t >= stop["from_s"]) & (t <= stop["to_s"])
        ok = np.flatnonzero(inside & np.isfinite(east) & np.isfinite(north) & np.isfinite(lat) & np.isfinite(lon))
        if ok.size == 0:
            continue
        ref = ok[0]
        m_per_deg = np.deg2rad(1.0) * EARTH_RADIUS_M
        e = east[ref] + (stop["mean_lon_deg"] - lon[ref]) * m_per_deg * np.cos(np.deg2rad(lat[ref]))
        n = north[ref] + (stop["mean_lat_deg"] - lat[ref]) * m_per_deg
        finite_up = up[inside][np.isfinite(up[inside])]
        u = float(np.mean(finite_up)) if finite_up.size else float("nan")
        east[inside], north[inside] = e, n
        if np.isfinite(u):
            up[inside] = u
        rings.append((float(e), float(n), u, float(stop["spread_m"])))
    return {"east_m": east, "north_m": north, "up_m": up}, rings


def vehicle_mesh(length: float) -> tuple[np.ndarray, np.ndarray]:
    """A wedge-nosed box, longest along body X, so forward is obvious from any side."""
    half_l, half_w, half_h = length / 2, length * 0.22, length * 0.14
    nose = half_l * 0.45  # where the taper starts
    v = np.array(
        [
            [-half_l, -half_w, -half_h],
            [nose, -half_w, -half_h],
            [nose, half_w, -half_h],
            [-half_l, half_w, -half_h],
            [-half_l, -half_w, half_h],
            [nose, -half_w, half_h],
            [nose, half_w, half_h],
            [-half_l, half_w, half_h],
            [half_l, 0.0, -half_h],
            [half_l, 0.0, half_h * 0.2],
        ],
        dtype=np.float32,
    )
    f = np.array(
        [
            [0, 2, 1],
            [0, 3, 2],  # bottom
            [4, 5, 6],
            [4, 6, 7],  # top
            [0, 1, 5],
            [0, 5, 4],  # right side (-Y)
            [3, 7, 6],
            [3, 6, 2],  # left side (+Y)
            [0, 4, 7],
            [0, 7, 3],  # back
            [1, 8, 9],
            [1, 9, 5],  # nose, right
            [2, 6, 9],
            [2, 9, 8],  # nose, left
            [5, 9, 6],  # nose, top
            [1, 2, 8],  # nose, bottom
        ],
        dtype=np.uint32,
    )
    return v, f


RING_SEGMENTS = 48
RING_RGB = (29, 79, 168)  # a stop's ring: the trace's stop colour
HIGHLIGHT_RGB = (229, 57, 53)  # the struck face: the red of a "high" event
_FACE_NAMES = {"front": (0, 1), "back": (0, -1), "left": (1, 1), "right": (1, -1), "top": (2, 1), "bottom": (2, -1)}


def face_axis(face: str) -> tuple[int, int]:
    """(body axis 0..2, sign +-1) of a face named as transport.orientation names it
    ("bottom (-Z)"), by its axis ("-Z") or by its word ("bottom"). ValueError otherwise."""
    text = face.strip().lower()
    m = re.search(r"([+-])\s*([xyz])\b", text)
    if m:
        return "xyz".index(m.group(2)), 1 if m.group(1) == "+" else -1
    word = text.split(" ")[0] if text else ""
    if word in _FACE_NAMES:
        return _FACE_NAMES[word]
    raise ValueError(
        f"{face!r} is not a face of the box: one of front (+X), back (-X), left (+Y), right (-Y), top (+Z), bottom (-Z)"
    )


def face_quad(half_extent: np.ndarray, axis: int, sign: int, outset: float) -> tuple[np.ndarray, np.ndarray]:
    """Two triangles covering one face of the box with these half extents (body axes),
    `outset` beyond it so it draws over the model (drawn double-sided)."""
    u, v = [k for k in range(3) if k != axis]
    corners = []
    for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        c = np.zeros(3)
        c[axis] = sign * (half_extent[axis] + outset)
        c[u], c[v] = a * half_extent[u], b * half_extent[v]
        corners.append(c)
    return np.array(corners, dtype=np.float32), np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)


class RecordingScene:
    """Builds and moves the scene of one recording on a viser server."""

    TRAJECTORY = "/trajectory"
    VEHICLE = "/vehicle"  # frame with the body axes; the model hangs below it
    MODEL = "/vehicle/model"
    HIGHLIGHT = "/vehicle/struck_face"  # the face an event struck, shown over the model
    REST_RINGS = "/stops"  # each stop's averaged position and the ring of its spread

    def __init__(self, server: viser.ViserServer, track: Track):
        self.server = server
        self.track = track
        self.t_s = float(track.t_s[0])
        self.follow = False
        self.highlighted_face: str | None = None  # as given to highlight_face
        self.focused_on_m: np.ndarray | None = None  # where focus() last put the cameras' look_at
        self._highlight = None
        pos = track.positions
        finite = np.isfinite(pos).all(axis=1)
        lo = pos[finite].min(axis=0) if finite.any() else np.zeros(3)
        hi = pos[finite].max(axis=0) if finite.any() else np.zeros(3)
        self.extent_m = float(max(np.max(hi - lo), 1.0))
        self.model_length_m = float(np.clip(self.extent_m * 0.11, 0.5, 500.0))
        speeds = track.speed_mps[np.isfinite(track.speed_mps)]
        self.speed_range_mps = (float(speeds.min()), float(speeds.max())) if len(speeds) else (0.0, 1.0)
        self._build(lo, hi)
        self.set_time(self.t_s)

    def _build(self, lo: np.ndarray, hi: np.ndarray) -> None:
        scene = self.server.scene
        scene.set_up_direction("+z")
        track = self.track
        step = max(1, int(np.ceil((len(track.t_s) - 1) / TRAJECTORY_MAX_SEGMENTS)))
        idx = np.arange(0, len(track.t_s), step)
        if idx[-1] != len(track.t_s) - 1:
            idx = np.append(idx, len(track.t_s) - 1)
        pts = track.positions[idx].astype(np.float32)
        if len(pts) >= 2:
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            rgb = speed_colors(track.speed_mps[idx], *self.speed_range_mps)
            colors = np.stack([rgb[:-1], rgb[1:]], axis=1)
            scene.add_line_segments(self.TRAJECTORY, segs, colors, thickness=3.0, thickness_units="screen")
        self._rest_rings(track.rest_rings, lo)
        marker = self.model_length_m * 0.18
        scene.add_icosphere("/start", radius=marker, color=(46, 160, 67), position=tuple(pts[0]))
        scene.add_icosphere("/end", radius=marker, color=(207, 34, 46), position=tuple(pts[-1]))
        centre = (lo + hi) / 2
        size = float(self.extent_m * 1.3)
        cell = float(10 ** np.floor(np.log10(max(size / 10, 1e-3))))
        scene.add_grid(
            "/ground",
            width=size,
            height=size,
            plane="xy",
            cell_size=cell,
            section_size=cell * 10,
            position=(float(centre[0]), float(centre[1]), float(lo[2])),
            shadow_opacity=0.0,
            fade_distance=size * 4,
            fade_from="origin",
        )
        self.vehicle = scene.add_frame(
            self.VEHICLE,
            show_axes=True,
            axes_length=self.model_length_m * 0.9,
            axes_radius=self.model_length_m * 0.03,
        )
        v, f = vehicle_mesh(self.model_length_m)
        self._model_half_extent = np.abs(v).max(axis=0).astype(np.float64)
        self.model = scene.add_mesh_simple(self.MODEL, v, f, color=(70, 110, 190), flat_shading=True, opacity=0.85)
        cam = self.server.initial_camera
        cam.look_at = tuple(float(c) for c in centre)
        # From the south and above, far enough that the whole extent fits the field of view.
        cam.fov = np.radians(55.0)
        distance = 0.5 * self.extent_m / np.tan(cam.fov / 2) * 1.25
        self.overview_distance_m = float(distance)
        cam.position = tuple(float(v) for v in centre + VIEW_FROM * distance)
        cam.up = (0.0, 0.0, 1.0)
        cam.near = max(0.01, self.model_length_m * 0.01)
        cam.far = max(1000.0, self.extent_m * 20)

    def _rest_rings(self, rings, lo: np.ndarray) -> None:
        """Each stop's spread as a ring around its averaged position (RING_SEGMENTS chords)."""
        for i, (e, n, u, radius_m) in enumerate(rings):
            z = u if np.isfinite(u) else float(lo[2])
            r = max(radius_m, self.model_length_m * 0.05)
            a = np.linspace(0.0, 2 * np.pi, RING_SEGMENTS + 1)
            pts = np.column_stack([e + r * np.cos(a), n + r * np.sin(a), np.full(a.size, z)]).astype(np.float32)
            segs = np.stack([pts[:-1], pts[1:]], axis=1)
            self.server.scene.add_line_segments(
                f"{self.REST_RINGS}/{i}",
                segs,
                np.full((RING_SEGMENTS, 2, 3), RING_RGB, dtype=np.uint8),
                thickness=2.0,
                thickness_units="screen",
            )
            self.server.scene.add_icosphere(
                f"{self.REST_RINGS}/{i}/mean", radius=self.model_length_m * 0.06, color=RING_RGB, position=(e, n, z)
            )

    def set_time(self, t_s: float, follow: bool | None = None, focus: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Put the model where and how the vehicle was at t_s (s since the recording start).

        With `follow` on, every connected camera keeps its offset from the model and moves
        with it, so a small model on a long track stays in view; `focus` first brings the
        cameras close to the model (focus())."""
        if follow is not None:
            self.follow = bool(follow)
        position, wxyz = self.track.pose_at(t_s)
        self.t_s = float(np.clip(t_s, self.track.t_s[0], self.track.t_s[-1]))
        with self.server.atomic():
            self.vehicle.position = position
            self.vehicle.wxyz = wxyz
        if focus:
            self.focus()
        if self.follow:
            for client in self.server.get_clients().values():
                cam = client.camera
                offset = np.asarray(cam.position) - np.asarray(cam.look_at)
                with client.atomic():
                    # position first: viser moves look_at along with the position
                    cam.position = position + offset
                    cam.look_at = position
        return position, wxyz

    def focus(self) -> np.ndarray:
        """Move every camera to the model where it is now, FOCUS_DISTANCE_MODEL_LENGTHS away
        along the camera's own line of sight (so the view turns no further than it must), for
        an event's replay: the box and its struck face fill the view instead of a dot on the
        whole track. Clients that connect later start there too. Returns the point looked at."""
        target = np.asarray(self.vehicle.position, dtype=np.float64)
        distance = self.model_length_m * FOCUS_DISTANCE_MODEL_LENGTHS

        def place(cam) -> None:
            sight = np.asarray(cam.position, dtype=np.float64) - np.asarray(cam.look_at, dtype=np.float64)
            norm = float(np.linalg.norm(sight))
            direction = sight / norm if norm > 1e-9 else VIEW_FROM
            cam.position = tuple(float(v) for v in target + direction * distance)
            cam.look_at = tuple(float(v) for v in target)

        place(self.server.initial_camera)
        for client in self.server.get_clients().values():
            with client.atomic():
                place(client.camera)
        self.focused_on_m = target
        return target

    def highlight_face(self, face: str | None) -> str | None:
        """Show the face an event struck (transport's name, e.g. "bottom (-Z)") in red over the
        model, so the replay of a drop or a knock says where the box was hit; None clears it.
        Returns the face shown. A name that is not a face raises ValueError, the scene unchanged."""
        axis_sign = face_axis(face) if face else None
        if self._highlight is not None:
            self._highlight.remove()
            self._highlight = None
        self.highlighted_face = None
        if axis_sign is None:
            return None
        v, f = face_quad(self._model_half_extent, *axis_sign, outset=self.model_length_m * 0.01)
        self._highlight = self.server.scene.add_mesh_simple(
            self.HIGHLIGHT, v, f, color=HIGHLIGHT_RGB, flat_shading=True, side="double"
        )
        self.highlighted_face = face
        return face

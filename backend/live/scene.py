"""The live 3D view: the board's model posed by the newest fused attitude, and the track
growing behind it, on a viser server of the viewer hub (backend/viewer/).

Records come at up to 100 Hz per board; a browser draws at 60 Hz at best. The pose is
therefore sent at most POSE_HZ times a second (always the newest), only while a browser
shows the view (each pose wakes viser's event loop: a server with many boards and no one
looking should not pay for it), and the track is added in pieces once a second so a long
session is a few hundred scene nodes, not a node per fix.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import viser

from backend.viewer import body_to_enu, speed_colors
from backend.viewer.scene import vehicle_mesh

POSE_HZ = 20.0
TRACK_PIECE_S = 1.0
TRACK_MAX_PIECES = 600  # then the oldest pieces are merged into one
MODEL_LENGTH_M = 2.0
SPEED_SCALE_MPS = (0.0, 30.0)


def _f(v) -> float:
    return float(v) if v is not None and math.isfinite(float(v)) else math.nan


class LiveScene:
    VEHICLE = "/vehicle"
    MODEL = "/vehicle/model"

    def __init__(self, server: viser.ViserServer, title: str = ""):
        self.server = server
        self._lock = threading.Lock()
        self._last_pose = 0.0
        self._last_piece = time.monotonic()
        self._pending: list[tuple[float, float, float, float]] = []  # east, north, up, speed
        self._last_point: tuple[float, float, float, float] | None = None
        self._pieces: list[tuple[str, np.ndarray, np.ndarray]] = []
        self._piece_seq = 0
        self.n_poses = 0
        self.watched = lambda: True  # set by the owner: is any browser showing this view?
        self.position = np.zeros(3)
        self.wxyz = np.array([1.0, 0.0, 0.0, 0.0])
        scene = server.scene
        scene.set_up_direction("+z")
        scene.add_grid(
            "/ground", width=200.0, height=200.0, plane="xy", cell_size=1.0, section_size=10.0, shadow_opacity=0.0
        )
        self.vehicle = scene.add_frame(
            self.VEHICLE, show_axes=True, axes_length=MODEL_LENGTH_M * 0.9, axes_radius=MODEL_LENGTH_M * 0.03
        )
        v, f = vehicle_mesh(MODEL_LENGTH_M)
        scene.add_mesh_simple(self.MODEL, v, f, color=(70, 110, 190), flat_shading=True, opacity=0.85)
        if title:
            scene.add_label("/title", title, position=(0.0, 0.0, MODEL_LENGTH_M * 1.5))
        cam = server.initial_camera
        cam.position = (-4.0, -8.0, 5.0)
        cam.look_at = (0.0, 0.0, 0.0)
        cam.up = (0.0, 0.0, 1.0)

    def reset(self) -> None:
        """A new streaming run: forget the old track."""
        with self._lock:
            for name, _, _ in self._pieces:
                self._remove(name)
            self._pieces.clear()
            self._pending.clear()
            self._last_point = None

    def _remove(self, name: str) -> None:
        try:
            self.server.scene.get_handle_by_name(name).remove()
        except (KeyError, AttributeError):
            pass

    def push(self, row: dict) -> None:
        """One fused row (the live wire form); cheap when nothing needs sending."""
        self.push_rows([row])

    def push_rows(self, rows: list[dict]) -> None:
        """A worker pass's fused rows (the live wire form): each position joins the track, the pose
        is the newest row with an attitude (the rows of a pass arrived together: an older one's
        pose would be drawn only to be replaced). Cheap when nothing needs sending."""
        if not rows:
            return
        now = time.monotonic()
        newest = None
        for row in rows:
            if not row.get("gps_valid"):
                continue
            e, n, u = _f(row.get("east_m")), _f(row.get("north_m")), _f(row.get("up_m"))
            if math.isfinite(e) and math.isfinite(n):
                point = (e, n, u if math.isfinite(u) else 0.0, _f(row.get("speed_mps")))
                tail = self._pending[-1] if self._pending else self._last_point
                if tail is None or point[:3] != tail[:3]:
                    self._pending.append(point)
                newest = point
        if newest is not None:
            self.position = np.array(newest[:3])
        if now - self._last_pose >= 1.0 / POSE_HZ and self.watched():
            for row in reversed(rows):
                roll, pitch, heading = (_f(row.get(k)) for k in ("roll_deg", "pitch_deg", "heading_deg"))
                if math.isfinite(roll) and math.isfinite(pitch):
                    self._last_pose = now
                    self._pose(roll, pitch, heading)
                    break
        if self._pending and now - self._last_piece >= TRACK_PIECE_S:
            self._last_piece = now
            self._add_piece()

    def _pose(self, roll: float, pitch: float, heading: float) -> None:
        rot = body_to_enu([roll], [pitch], [heading if math.isfinite(heading) else 0.0])[0]
        x, y, z, w = rot.as_quat()
        self.wxyz = np.array([w, x, y, z])
        with self.server.atomic():
            self.vehicle.wxyz = self.wxyz
            self.vehicle.position = self.position
        self.n_poses += 1

    def _add_piece(self) -> None:
        with self._lock:
            pts = ([self._last_point] if self._last_point else []) + self._pending
            self._last_point = self._pending[-1]
            self._pending = []
            if len(pts) < 2:
                return
            arr = np.array(pts, dtype=np.float64)
            xyz = arr[:, :3].astype(np.float32)
            rgb = speed_colors(arr[:, 3], *SPEED_SCALE_MPS)
            self._piece_seq += 1
            name = f"/track/p{self._piece_seq:06d}"
            self._draw(name, xyz, rgb)
            self._pieces.append((name, xyz, rgb))
            if len(self._pieces) > TRACK_MAX_PIECES:
                old = self._pieces[: TRACK_MAX_PIECES // 2]
                self._pieces = self._pieces[TRACK_MAX_PIECES // 2 :]
                xyz = np.concatenate([p[1] for p in old])
                rgb = np.concatenate([p[2] for p in old])
                for n, _, _ in old:
                    self._remove(n)
                self._piece_seq += 1
                merged = f"/track/p{self._piece_seq:06d}"
                self._draw(merged, xyz, rgb)
                self._pieces.insert(0, (merged, xyz, rgb))

    def _draw(self, name: str, xyz: np.ndarray, rgb: np.ndarray) -> None:
        segs = np.stack([xyz[:-1], xyz[1:]], axis=1)
        colors = np.stack([rgb[:-1], rgb[1:]], axis=1)
        self.server.scene.add_line_segments(name, segs, colors, thickness=3.0, thickness_units="screen")

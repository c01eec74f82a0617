"""The 3D scene: attitude conventions into ENU, the pose at a time, and what a real viser
server holds after a scene is built and moved."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from backend.viewer import RecordingScene, Track, ViewerHub, body_to_enu, speed_colors

FWD, LEFT, UP = np.eye(3)


def test_heading_is_clockwise_from_north():
    # heading 0: forward points north (+y); heading 90: east (+x); 180: south; 270: west.
    for heading, expected in [(0, (0, 1, 0)), (90, (1, 0, 0)), (180, (0, -1, 0)), (270, (-1, 0, 0))]:
        np.testing.assert_allclose(body_to_enu([0], [0], [heading]).apply(FWD)[0], expected, atol=1e-12)


def test_pitch_nose_up_is_positive():
    fwd = body_to_enu([0], [30], [0]).apply(FWD)[0]
    np.testing.assert_allclose(fwd, (0, np.cos(np.radians(30)), np.sin(np.radians(30))), atol=1e-12)


def test_roll_right_side_down_is_positive():
    # Facing north, the left side (+Y body) points west; rolling right side down lifts it.
    left = body_to_enu([20], [0], [0]).apply(LEFT)[0]
    assert left[2] == pytest.approx(np.sin(np.radians(20)))
    assert left[0] == pytest.approx(-np.cos(np.radians(20)))


@given(
    roll=st.floats(-80, 80),
    pitch=st.floats(-80, 80),
    heading=st.floats(0, 360, exclude_max=True),
)
def test_body_up_tilts_by_roll_and_pitch(roll, pitch, heading):
    """The body Z axis in ENU has the vertical component cos(roll) cos(pitch), whatever the heading."""
    up = body_to_enu([roll], [pitch], [heading]).apply(UP)[0]
    assert up[2] == pytest.approx(np.cos(np.radians(roll)) * np.cos(np.radians(pitch)), abs=1e-9)
    fwd = body_to_enu([roll], [pitch], [heading]).apply(FWD)[0]
    assert np.degrees(np.arcsin(np.clip(fwd[2], -1, 1))) == pytest.approx(pitch, abs=1e-6)


def _track(n: int = 101) -> Track:
    t = np.linspace(0.0, 100.0, n)
    return Track(
        t_s=t,
        east_m=t * 2.0,
        north_m=np.zeros(n),
        up_m=np.zeros(n),
        speed_mps=np.full(n, 2.0),
        roll_deg=np.zeros(n),
        pitch_deg=np.zeros(n),
        heading_deg=np.where(t < 50, 0.0, 90.0),
    )


def test_pose_interpolates_position_and_clamps_to_the_span():
    track = _track()
    pos, _ = track.pose_at(25.5)
    np.testing.assert_allclose(pos, (51.0, 0, 0))
    np.testing.assert_allclose(track.pose_at(-10)[0], track.pose_at(0)[0])
    np.testing.assert_allclose(track.pose_at(1e9)[0], track.pose_at(100)[0])


def test_heading_across_north_interpolates_the_short_way():
    t = np.array([0.0, 1.0])
    track = Track(
        t_s=t,
        east_m=t,
        north_m=t,
        up_m=t,
        speed_mps=t,
        roll_deg=t * 0,
        pitch_deg=t * 0,
        heading_deg=np.array([350.0, 10.0]),
    )
    _, wxyz = track.pose_at(0.5)
    from scipy.spatial.transform import Rotation

    fwd = Rotation.from_quat([wxyz[1], wxyz[2], wxyz[3], wxyz[0]]).apply(FWD)
    np.testing.assert_allclose(fwd, (0, 1, 0), atol=1e-9)  # heading 0, not 180


def test_gaps_in_attitude_are_bridged_not_fatal():
    track = _track()
    track_nan = Track(
        t_s=track.t_s,
        east_m=np.where(track.t_s > 90, np.nan, track.east_m),
        north_m=track.north_m,
        up_m=track.up_m,
        speed_mps=track.speed_mps,
        roll_deg=np.where((track.t_s > 10) & (track.t_s < 20), np.nan, 5.0),
        pitch_deg=track.pitch_deg,
        heading_deg=track.heading_deg,
    )
    pos, wxyz = track_nan.pose_at(15.0)
    assert np.isfinite(pos).all() and np.isfinite(wxyz).all()
    assert np.isfinite(track_nan.pose_at(95.0)[0]).all()


def test_speed_colors_span_the_scale():
    rgb = speed_colors(np.array([0.0, 5.0, 10.0, np.nan]), 0.0, 10.0)
    assert rgb.dtype == np.uint8 and rgb.shape == (4, 3)
    np.testing.assert_array_equal(rgb[0], (68, 1, 84))  # viridis low end
    np.testing.assert_array_equal(rgb[2], (253, 231, 37))  # viridis high end
    np.testing.assert_array_equal(rgb[3], (150, 150, 150))  # unknown speed: grey


def test_scene_on_a_real_viser_server_holds_trajectory_and_model_and_moves():
    hub = ViewerHub()
    try:
        session = hub.create("test", lambda server: RecordingScene(server, _track()))
        scene = session.server.scene
        for name in (RecordingScene.TRAJECTORY, RecordingScene.VEHICLE, RecordingScene.MODEL, "/start", "/end"):
            assert scene.get_handle_by_name(name) is not None, name
        vehicle = scene.get_handle_by_name(RecordingScene.VEHICLE)
        session.scene.set_time(10.0)
        np.testing.assert_allclose(vehicle.position, (20.0, 0, 0))
        before = np.array(vehicle.wxyz)
        session.scene.set_time(80.0)
        np.testing.assert_allclose(vehicle.position, (160.0, 0, 0))
        assert not np.allclose(before, vehicle.wxyz)  # heading 0 -> 90
        assert session.port > 0 and session.port != 8080
    finally:
        hub.close_all()
    assert hub.sessions() == []


def test_hub_closes_idle_sessions_and_keeps_connected_ones():
    hub = ViewerHub(idle_close_s=0.0, max_sessions=2)
    try:
        a = hub.create("a", lambda server: None)
        a.connections = 1
        b = hub.create("b", lambda server: None)  # creating b closes nothing: a is connected
        c = hub.create("c", lambda server: None)  # closes b, idle
        tokens = {s.token for s in hub.sessions()}
        assert a.token in tokens and c.token in tokens and b.token not in tokens
        with pytest.raises(KeyError):
            hub.get(b.token)
    finally:
        hub.close_all()


def test_gaps_are_the_stretches_without_samples():
    t = np.concatenate([np.arange(0, 10, 0.2), np.arange(20, 30, 0.2)])
    z = np.zeros_like(t)
    track = Track(t_s=t, east_m=z, north_m=z, up_m=z, speed_mps=z, roll_deg=z, pitch_deg=z, heading_deg=z)
    (gap,) = track.gaps()
    assert gap[0] == pytest.approx(9.8) and gap[1] == pytest.approx(20.0)
    assert _track().gaps() == []


def test_attitude_between_samples_is_the_slerp_of_its_neighbours():
    from scipy.spatial.transform import Slerp

    t = np.array([0.0, 2.0])
    z = np.zeros(2)
    track = Track(
        t_s=t,
        east_m=z,
        north_m=z,
        up_m=z,
        speed_mps=z,
        roll_deg=np.array([0.0, 40.0]),
        pitch_deg=np.array([10.0, -20.0]),
        heading_deg=np.array([30.0, 120.0]),
    )
    ref = Slerp(t, body_to_enu([0, 40], [10, -20], [30, 120]))([0.5])[0].as_quat()
    _, wxyz = track.pose_at(0.5)
    got = np.array([wxyz[1], wxyz[2], wxyz[3], wxyz[0]])
    assert abs(abs(np.dot(got, ref)) - 1.0) < 1e-9


def test_the_struck_face_is_highlighted_over_that_face_of_the_model():
    from backend.viewer.scene import face_axis

    assert face_axis("bottom (-Z)") == (2, -1) and face_axis("+X") == (0, 1) and face_axis("left") == (1, 1)
    with pytest.raises(ValueError, match="not a face"):
        face_axis("sideways")
    hub = ViewerHub()
    try:
        session = hub.create("test", lambda server: RecordingScene(server, _track()))
        rs, scene = session.scene, session.server.scene
        assert rs.highlighted_face is None and scene.get_handle_by_name(RecordingScene.HIGHLIGHT) is None
        assert rs.highlight_face("bottom (-Z)") == "bottom (-Z)"
        quad = scene.get_handle_by_name(RecordingScene.HIGHLIGHT)
        model_z = np.asarray(scene.get_handle_by_name(RecordingScene.MODEL).vertices)[:, 2]
        z = np.asarray(quad.vertices)[:, 2]
        assert np.all(z < model_z.min())  # under the model's bottom, all four corners
        assert tuple(quad.color) == (229, 57, 53)
        with pytest.raises(ValueError):
            rs.highlight_face("nowhere")
        rs.highlight_face("front (+X)")  # another event: one highlight, on the new face
        x = np.asarray(scene.get_handle_by_name(RecordingScene.HIGHLIGHT).vertices)[:, 0]
        model_x = np.asarray(scene.get_handle_by_name(RecordingScene.MODEL).vertices)[:, 0]
        assert np.all(x > model_x.max()) and rs.highlighted_face == "front (+X)"
        assert rs.highlight_face(None) is None
        assert scene.get_handle_by_name(RecordingScene.HIGHLIGHT) is None
    finally:
        hub.close_all()

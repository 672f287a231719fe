"""SET_POSITION_TARGET_* decoding: frames, type_mask combinations and refusals."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from autopilot.geo import Home
from autopilot.mavlink import offboard_position as op
from autopilot.mavlink.codec import M

IGN_POS, IGN_VEL, IGN_ACC = 0b111, 0b111000, 0b111000000
IGN_YAW, IGN_YAW_RATE = 1024, 2048


class Router:
    def __init__(self):
        self.texts = []

    def statustext(self, sev, text, peer=None):
        self.texts.append(text)


def service(yaw_deg=90.0, pos=(10.0, 20.0, -5.0)):
    est = SimpleNamespace(position_ned_m=pos, euler_rad=(0.0, 0.0, math.radians(yaw_deg)))
    got = []
    v = SimpleNamespace(
        est=est, time_s=3.0, home=Home(47.0, 8.0, 500.0), set_offboard_target=got.append
    )
    r = Router()
    return op.PositionTargetService(r, v), got, r


def local(frame, mask, x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0, yaw=0.0, yaw_rate=0.0):
    return M.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, frame, mask, x, y, z, vx, vy, vz, 0.0, 0.0, 0.0, yaw, yaw_rate
    )


def test_local_ned_position_and_yaw():
    s, got, _ = service()
    s.handle(local(1, IGN_VEL | IGN_ACC | IGN_YAW_RATE, 5, 6, -7, yaw=1.0), None)
    (t,) = got
    assert t.pos_ne_m == (5, 6) and t.alt_m == 7 and t.yaw_rad == 1.0
    assert t.vel_ne_m_s is None and t.yaw_rate_rad_s is None and t.time_s == 3.0


def test_body_frames_rotate_by_heading_and_offset_from_here():
    for frame in (8, 9, 12):
        s, got, _ = service(yaw_deg=90.0)
        s.handle(local(frame, IGN_POS | IGN_ACC | IGN_YAW, vx=2.0, yaw_rate=0.5), None)
        (t,) = got
        assert t.vel_ne_m_s == pytest.approx((0.0, 2.0), abs=1e-9)  # forward = east
        assert t.climb_m_s == 0.0 and t.yaw_rate_rad_s == 0.5
    s, got, _ = service(yaw_deg=90.0)
    s.handle(local(12, IGN_VEL | IGN_ACC | IGN_YAW | IGN_YAW_RATE, x=3.0, z=-1.0), None)
    assert got[0].pos_ne_m == pytest.approx((10.0, 23.0)) and got[0].alt_m == pytest.approx(6.0)
    s, got, _ = service()
    s.handle(local(7, IGN_VEL | IGN_ACC | IGN_YAW | IGN_YAW_RATE, x=1.0, y=1.0), None)
    assert got[0].pos_ne_m == (11.0, 21.0)  # LOCAL_OFFSET_NED: NED, from here


def test_global_int_relative_and_amsl():
    s, got, _ = service()
    mask = IGN_VEL | IGN_ACC | IGN_YAW_RATE
    for frame, alt, want in ((6, 8.0, 8.0), (5, 508.0, 8.0)):
        s.handle(
            M.MAVLink_set_position_target_global_int_message(
                0, 1, 1, frame, mask, 470001000, 80000000, alt, 0, 0, 0, 0, 0, 0, 0, 0
            ),
            None,
        )
        assert got[-1].alt_m == pytest.approx(want)
        assert got[-1].pos_ne_m[0] == pytest.approx(11.1, abs=0.1)


@pytest.mark.parametrize(
    ("msg", "why"),
    [
        (local(1, IGN_VEL | IGN_ACC | 512), "FORCE_SET"),
        (local(20, IGN_VEL | IGN_ACC), "frame 20"),
        (local(1, 0b110 | IGN_VEL | IGN_ACC), "x and y together"),
        (local(1, IGN_POS | IGN_VEL | IGN_ACC | IGN_YAW | IGN_YAW_RATE), "commands nothing"),
        (local(1, IGN_POS | IGN_ACC, vx=float("nan")), "vx is nan"),
        (local(1, IGN_POS | IGN_ACC, vx=80.0), "beyond"),
    ],
)
def test_refusals_say_why_and_change_nothing(msg, why):
    s, got, r = service()
    assert s.handle(msg, None)
    assert got == [] and why in r.texts[0], r.texts

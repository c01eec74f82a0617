"""Trips for benchmarks/events.py, built from the simulator's own parts (MotionBuilder and its
events), so that every event has a known truth:

- `handling-yard`: many events in one trip: drops from 0.1-1.2 m onto each face, knocks of
  1-20 g, tilts of 25-80 deg, tip-overs onto a side (left lying while the board idles),
  upside-down, carrying, a short truck ride with bumps;
- `long-haul`: hours of truck, ship and carrying with nothing but the road's bumps and the
  sea's rolling, for the false events per ten hours of transport;
- `rough-road`: made to break the burst detectors: a truck on a rough road with many bumps up
  to 10 cm (some throw the box off the bed: |a| under 0.35 g for 0.1 s, a drop's free fall to a
  naive test) and one real 0.3 m drop at a stop among them; then a forklift day of light knocks
  (below 1.5 g, under every profile's shock limit) and one real knock of about 8 g.

`register()` adds them to the simulator's scenario table for this process only (the simulator
itself is not changed), so `simulator.simulate("handling-yard", ...)` runs them through the
same board, firmware triggers and flash as the built-in scenarios.
"""

from __future__ import annotations

import numpy as np

import simulator.scenarios as scenarios
from simulator.events import Bump, Drop, Knock, Waves
from simulator.motion import SHIP, TRUCK, MotionBuilder
from simulator.scenarios import TAIYUAN, ScenarioSpec, _terrain, _utc_ms

# faces put down for a drop: (name, attitude offset heading/pitch_up/roll in deg)
DROP_FACES = [
    ("bottom", (0, 0, 0)),
    ("right", (0, 0, 90)),
    ("left", (0, 0, -90)),
    ("front", (0, -90, 0)),
    ("back", (0, 90, 0)),
    ("top", (0, 0, 180)),
]


def _upright(mb: MotionBuilder, seconds: float = 2.0) -> None:
    mb.move(seconds, att_deg=(np.rad2deg(mb.attitude[0]), 0.0, 0.0))


def handling_yard(seed: int, scale: float) -> ScenarioSpec:
    rng = np.random.default_rng([seed, 201])
    mb = MotionBuilder(
        *TAIYUAN, _utc_ms(2026, 7, 1, 1, 0, 0, 250), rng, heading_deg=float(rng.uniform(0, 360)), temp_c=22.0
    )
    mb.still(120.0, "power-on in the yard")
    kinds = ["drop"] * 8 + ["knock"] * 6 + ["tilt"] * 5 + ["tip_over", "upside_down", "carry", "carry", "truck"]
    rng.shuffle(kinds)
    n_faces = 0
    for kind in kinds:
        mb.still(float(rng.uniform(70.0, 110.0)), "standing in the yard")
        if kind == "drop":
            face, att = DROP_FACES[n_faces % len(DROP_FACES)] if n_faces < 6 else DROP_FACES[int(rng.integers(0, 6))]
            n_faces += 1
            if face != "bottom":
                mb.move(2.5, d_att_deg=att, name=f"turned onto its {face}")
                mb.still(3.0)
            h = float(rng.uniform(0.1, 1.2))
            d = mb.add(
                Drop.at(
                    mb.now,
                    height_m=h,
                    impact_s=float(rng.uniform(0.008, 0.05)),
                    bounce_roll_deg=float(rng.uniform(-8, 8)),
                    bounce_pitch_deg=float(rng.uniform(-6, 6)),
                ),
                f"dropped from {h:.2f} m onto its {face}",
            )
            mb.still(d.t1 - mb.now + 2.0)
            if face != "bottom":
                _upright(mb, 2.5)
        elif kind == "knock":
            amp = float(rng.uniform(0.004, 0.025))
            dur = float(rng.uniform(0.04, 0.12))
            ang = float(rng.uniform(0, 2 * np.pi))
            t = mb.now + 1.0
            mb.add(
                Knock(
                    t,
                    t + dur,
                    name="knock",
                    east_m=amp * np.cos(ang),
                    north_m=amp * np.sin(ang),
                    yaw_deg=float(rng.uniform(-2, 2)),
                ),
                "knocked",
            )
            mb.still(3.0)
        elif kind == "tilt":
            ang = float(rng.uniform(25.0, 80.0))
            axis = int(rng.integers(0, 2))
            sign = 1 if rng.uniform() < 0.5 else -1
            d_att = (0.0, sign * ang, 0.0) if axis == 0 else (0.0, 0.0, sign * ang)
            mb.move(float(rng.uniform(1.0, 2.5)), d_att_deg=d_att, name=f"tilted {ang:.0f} deg")
            mb.still(float(rng.uniform(3.0, 20.0)))
            _upright(mb, float(rng.uniform(1.0, 2.5)))
        elif kind == "tip_over":
            mb.move(1.5, d_att_deg=(0, 0, 90), name="tipped onto its side")
            mb.still(float(rng.uniform(150.0, 300.0)), "lying on its side")
            _upright(mb, 2.0)
        elif kind == "upside_down":
            mb.move(3.0, d_att_deg=(0, 0, 180), name="turned upside down")
            mb.still(float(rng.uniform(20.0, 60.0)), "upside down")
            mb.move(3.0, d_att_deg=(0, 0, -180))
        elif kind == "carry":
            mb.move(2.0, d_pos=(0, 0, 1.0), d_att_deg=(5, 3, -2), name="picked up")
            here = mb.position[:2]
            ang = float(rng.uniform(0, 2 * np.pi))
            dist = float(rng.uniform(20.0, 60.0))
            mb.walk([here + dist * np.array([np.cos(ang), np.sin(ang)])], name="carried across the yard")
            mb.move(2.0, d_pos=(0, 0, -1.0), d_att_deg=(0, -3, 2), name="put down")
            _upright(mb, 1.0)
        elif kind == "truck":
            t0 = mb.now
            here = mb.position[:2]
            route = [
                here + np.array(p)
                for p in [(300.0, 200.0), (900.0, -100.0), (1500.0, 400.0), (600.0, 900.0), (50.0, 100.0)]
            ]
            mb.route(route, TRUCK, 12.0, stops=[(0.5, 25)], name="trucked round the yard")
            tv, vv = np.asarray(mb.speed_log_t), np.asarray(mb.speed_log_v)
            moving = tv[(tv > t0 + 20) & (tv < mb.now - 20) & (vv > 6.0)]
            for tb in np.sort(rng.choice(moving, 4, replace=False)) if moving.size > 4 else []:
                mb.add(
                    Bump(
                        tb,
                        tb + rng.uniform(0.25, 0.5),
                        name="bump",
                        height_m=rng.uniform(0.03, 0.08),
                        pitch_deg=rng.uniform(0.8, 2.5),
                        roll_deg=rng.uniform(-1.5, 1.5),
                    )
                )
    mb.still(150.0, "standing in the yard")
    return ScenarioSpec("handling-yard", mb.build())


def long_haul(seed: int, scale: float) -> ScenarioSpec:
    """About 3 h of truck, 3 h of ship and 1 h of carrying (at scale 1), with bumps only."""
    rng = np.random.default_rng([seed, 202])
    S = scale
    mb = MotionBuilder(*TAIYUAN, _utc_ms(2026, 7, 2, 0, 0, 0, 500), rng, heading_deg=0.0, temp_c=20.0)
    far = np.array([-150000.0, 80000.0]) * S
    mb.terrain = _terrain([(0, 0, 0.0), (*far, -200.0)], rng)
    mb.still(120.0, "power-on at the depot")
    t0 = mb.now
    pts = [far * f + np.array([3000.0, -2000.0]) * np.sin(7 * f) * S for f in np.linspace(0.1, 1.0, 9)]
    mb.route(pts, TRUCK, 16.0, stops=[(0.3, 40), (0.6, 30)], name="trucked")
    leg = (t0, mb.now)
    mb.still(120.0, "arrived at the port")
    mb.move(2.0, d_pos=(0, 0, 1.0), name="picked up")
    mb.walk([mb.position[:2] + np.array([-15.0, 10.0])], name="carried aboard")
    mb.move(2.0, d_pos=(0, 0, -1.0), name="put down on deck")
    _upright(mb, 1.0)
    mb.still(120.0, "ship moored")
    t0 = mb.now
    deck = mb.position[:2]
    mb.route(
        [deck + np.array(p) * S for p in [(-15000, -12000), (-25000, -28000), (-35000, -45000)]],
        SHIP,
        5.5,
        name="shipped",
    )
    mb.add(
        Waves(
            t0,
            mb.now,
            name="waves",
            roll_deg=float(rng.uniform(3.0, 6.0)),
            pitch_deg=1.5,
            heave_m=0.5,
            phases=rng.uniform(0, 6.3, 7),
        )
    )
    mb.still(120.0, "ship docked")
    mb.move(2.0, d_pos=(0, 0, 1.0), name="picked up")
    here = mb.position[:2]
    loop = [
        here + 150.0 * np.array([np.cos(a), np.sin(a)]) for a in np.linspace(0.3, 2 * np.pi * max(1, round(5 * S)), 60)
    ]
    mb.walk(loop, name="carried round the warehouse")
    mb.move(2.0, d_pos=(0, 0, -1.0), name="put down")
    _upright(mb, 1.0)
    mb.still(150.0, "standing")
    n_bumps = max(2, int(12 * (leg[1] - leg[0]) / 3600.0))
    tv, vv = np.asarray(mb.speed_log_t), np.asarray(mb.speed_log_v)
    moving = tv[(tv > leg[0] + 30) & (tv < leg[1] - 30) & (vv > 6.0)]
    for tb in np.sort(rng.choice(moving, n_bumps, replace=False)) if moving.size > n_bumps else []:
        mb.add(
            Bump(
                tb,
                tb + rng.uniform(0.3, 0.6),
                name="bump",
                height_m=rng.uniform(0.015, 0.05),
                pitch_deg=rng.uniform(0.8, 2.5),
                roll_deg=rng.uniform(-1.5, 1.5),
            )
        )
    return ScenarioSpec("long-haul", mb.build())


def _bumps(mb: MotionBuilder, rng, t0: float, t1: float, n: int, height_m: tuple, dur_s: tuple) -> None:
    tv, vv = np.asarray(mb.speed_log_t), np.asarray(mb.speed_log_v)
    moving = tv[(tv > t0 + 20) & (tv < t1 - 20) & (vv > 6.0)]
    times = np.sort(rng.choice(moving, n, replace=False)) if moving.size > n else np.zeros(0)
    keep = times[np.concatenate([[True], np.diff(times) > 3.0])] if times.size else times  # one bump at a time
    for tb in keep:
        mb.add(
            Bump(
                tb,
                tb + rng.uniform(*dur_s),
                name="bump",
                height_m=rng.uniform(*height_m),
                pitch_deg=rng.uniform(0.8, 2.5),
                roll_deg=rng.uniform(-1.5, 1.5),
            )
        )


def rough_road(seed: int, scale: float) -> ScenarioSpec:
    """A rough road's bumps with a real drop among them, then a forklift day's knocks with one shock."""
    rng = np.random.default_rng([seed, 203])
    mb = MotionBuilder(*TAIYUAN, _utc_ms(2026, 7, 3, 2, 0, 0, 750), rng, heading_deg=30.0, temp_c=18.0)
    mb.still(120.0, "power-on at the depot")
    for leg in range(2):
        t0 = mb.now
        here = mb.position[:2]
        sign = 1.0 if leg == 0 else -1.0
        route = [here + sign * np.array(p) for p in [(800.0, 300.0), (2000.0, -400.0), (3200.0, 600.0), (4200.0, 0.0)]]
        mb.route(route, TRUCK, 12.0, stops=[(0.5, 20)], name="trucked on a rough road")
        _bumps(mb, rng, t0, mb.now, max(4, int(round(30 * scale))), (0.02, 0.10), (0.2, 0.6))
        mb.still(90.0, "unloading stop")
        if leg == 0:
            h = float(rng.uniform(0.28, 0.32))
            d = mb.add(Drop.at(mb.now, height_m=h, impact_s=float(rng.uniform(0.01, 0.04))), f"dropped from {h:.2f} m")
            mb.still(d.t1 - mb.now + 60.0, "standing after the drop")
    # the forklift day: light knocks at the dock (0.2-1.25 g) and one real knock
    n_knocks = max(4, int(round(14 * scale)))
    real = int(rng.integers(0, n_knocks))
    for i in range(n_knocks):
        mb.still(float(rng.uniform(20.0, 45.0)), "standing at the dock")
        ang = float(rng.uniform(0, 2 * np.pi))
        amp, dur = (0.015, 0.06) if i == real else (float(rng.uniform(0.002, 0.005)), float(rng.uniform(0.09, 0.15)))
        t = mb.now + 1.0
        mb.add(Knock(t, t + dur, name="knock", east_m=amp * np.cos(ang), north_m=amp * np.sin(ang), yaw_deg=0.5))
        mb.still(3.0)
    mb.still(150.0, "standing")
    return ScenarioSpec("rough-road", mb.build())


BENCH_SCENARIOS = {
    "handling-yard": (
        handling_yard,
        "many handling events with known truth: drops onto each face, knocks, tilts, "
        "tip-overs, upside-down, carrying, bumps",
    ),
    "long-haul": (long_haul, "hours of truck, ship and carrying with only bumps and waves (false-event rate)"),
    "rough-road": (
        rough_road,
        "a rough road's bumps (up to 10 cm) with a real 0.3 m drop among them, then a forklift day of "
        "light knocks with one real shock",
    ),
}


def register() -> None:
    for name, (builder, text) in BENCH_SCENARIOS.items():
        scenarios.BUILDERS[name] = builder
        scenarios.SCENARIOS[name] = text

"""Hypothesis properties of Controller.step over arbitrary finite input sequences: missing
robots, repeated and old states, jumps in time, plant restarts, dead plants, goal requests.
It never raises, every command is within the robot's limits, the bookkeeping holds, and two
runs of the same sequence give identical outputs."""

from __future__ import annotations

from dataclasses import dataclass

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from controller.core.api import TickInput, TickOutput
from controller.core.config import CoreConfig
from controller.core.controller import Controller
from controller.core.formation import default_formation
from controller.core.modes import TRANSITIONS, Trigger
from controller.core.table import builtin_table
from protocol.messages import GoalRequest, Mode, Pose, RobotState, Twist
from tests.strategies import goal_requests

F = default_formation()
CFG = CoreConfig()
LIM = CFG.limits
TABLE = {(t.source, t.trigger, t.target) for t in TRANSITIONS}


@dataclass
class Cursor:
    """A plausible robot stream the strategy perturbs: seq, tick, time, pose."""

    session: int = 1
    seq: int = 0
    tick: int = 0
    t: float = 0.0
    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0


@st.composite
def tick_inputs(draw: st.DrawFn) -> list[tuple[TickInput, dict[str, int]]]:
    """A sequence of ticks. Each robot's stream advances normally most of the time and
    otherwise repeats, skips, goes back, restarts or jumps. cmd_seq picks are resolved when the
    sequence is played (they name commands the controller sent), so they are stored apart."""
    n = draw(st.integers(1, 40))
    cursors = {rid: Cursor(x=float(i)) for i, rid in enumerate(F.robots)}
    ticks: list[tuple[TickInput, dict[str, int]]] = []
    t = 0.0
    for k in range(n):
        t += draw(st.sampled_from([0.01, 0.01, 0.01, 0.0, 0.3, -0.05, 5.0]))
        states = []
        lags: dict[str, int] = {}
        for rid in F.robots:
            c = cursors[rid]
            what = draw(
                st.sampled_from(
                    ["step"] * 8 + ["missing", "repeat", "skip", "back", "restart", "jump"]
                )
            )
            if what == "missing":
                continue
            if what == "step":
                c.seq += 1
                c.tick += 1
                c.t += 0.01
                c.x += draw(st.floats(-0.02, 0.02))
                c.theta += draw(st.floats(-0.1, 0.1))
            elif what == "skip":
                c.seq += draw(st.integers(2, 5))
                c.t += 0.03
            elif what == "back":
                c.seq = max(0, c.seq - 2)
            elif what == "restart":
                c.session += 1
                c.seq = c.tick = 0
                c.t = 0.0
            elif what == "jump":
                c.x += draw(st.floats(-100, 100))
                c.t += draw(st.floats(-1, 1))
            c.t = max(c.t, 0.0)
            lags[rid] = draw(st.sampled_from([1, 1, 1, 2, 0, -1, 1000]))  # which command
            states.append(
                RobotState(
                    rid,
                    c.session,
                    c.seq,
                    c.tick,
                    c.t,
                    Pose(c.x, c.y, c.theta),
                    Twist(draw(st.floats(-2, 2)), draw(st.floats(-8, 8))),
                    -1,
                    draw(st.sampled_from([0, 0, 0, 1, 2])),
                )
            )
        reqs: tuple[GoalRequest, ...] = tuple(draw(st.lists(goal_requests(), max_size=2)))
        ticks.append(
            (
                TickInput(
                    k,
                    t,
                    tuple(states),
                    plant_alive=draw(st.sampled_from([True] * 9 + [False])),
                    requests=reqs,
                ),
                lags,
            )
        )
    return ticks


def play(seq: list[tuple[TickInput, dict[str, int]]]) -> list[TickOutput]:
    ctl = Controller(CFG, F, builtin_table(), session=3)
    outs: list[TickOutput] = []
    sent: dict[str, int] = {rid: -1 for rid in F.robots}
    for inp, lags in seq:
        states = tuple(
            _with_cmd(s, sent[s.robot] - lags[s.robot] + 1 if lags[s.robot] < 1000 else 10**9)
            for s in inp.states
        )
        out = ctl.step(TickInput(inp.tick, inp.t, states, inp.plant_alive, inp.requests))
        outs.append(out)
        for c in out.commands:
            sent[c.robot] = c.seq
    return outs


def _with_cmd(s: RobotState, cmd_seq: int) -> RobotState:
    return RobotState(
        s.robot, s.session, s.seq, s.tick, s.t, s.pose, s.twist, max(cmd_seq, -1), s.flags
    )


SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(tick_inputs())
def test_never_raises_and_commands_are_within_limits(
    seq: list[tuple[TickInput, dict[str, int]]],
) -> None:
    outs = play(seq)
    prev: dict[str, tuple[float, float]] = {}
    event_seq = 0
    for (inp, _), out in zip(seq, outs, strict=True):
        assert [c.robot for c in out.commands] == list(F.robots)
        assert [r.robot for r in out.robots] == list(F.robots)
        assert len(out.replies) == len(inp.requests)
        measured = {s.robot: LIM.saturate(s.twist.v, s.twist.w) for s in inp.states}
        for c in out.commands:
            v, w = c.twist.v, c.twist.w
            assert c.session == 3 and c.seq == outs.index(out)
            assert LIM.within_speed(v, w)
            if c.robot in prev:
                pv, pw = prev[c.robot]
                base = [(pv, pw)] + ([measured[c.robot]] if c.robot in measured else [])
                assert any(LIM.within_accel(v, w, bv, bw, CFG.period_s) for bv, bw in base)
            prev[c.robot] = (v, w)
        for e in out.events:
            assert e.seq == event_seq
            event_seq += 1
            assert e.trigger is not None and e.reason.startswith(f"{e.trigger.value}: ")
            if e.trigger is Trigger.CONTACT:  # a notice: the mode stays
                assert e.from_mode is e.to_mode
            else:
                assert (e.from_mode, e.trigger, e.to_mode) in TABLE


@SETTINGS
@given(tick_inputs())
def test_two_runs_give_identical_outputs(seq: list[tuple[TickInput, dict[str, int]]]) -> None:
    assert play(seq) == play(seq)


@dataclass(frozen=True)
class Episode:
    """A closed-loop run with the kinematic plant, perturbed at chosen ticks."""

    ticks: int
    faults: tuple[tuple[int, str, float], ...]  # (tick, robot, loe γ)
    drops: tuple[tuple[int, int, str | None], ...]  # (from, to, robot or None: all)
    restarts: tuple[int, ...]
    dead: tuple[tuple[int, int], ...]  # plant_alive False in [from, to)
    requests: tuple[tuple[int, GoalRequest], ...]
    noise: bool
    seed: int


robots = st.sampled_from(F.robots)
episodes = st.builds(
    Episode,
    st.integers(50, 300),
    st.lists(
        st.tuples(st.integers(0, 300), robots, st.sampled_from([0.0, 0.1, 0.3, 0.6, 0.97])),
        max_size=4,
    ).map(tuple),
    st.lists(
        st.tuples(st.integers(0, 300), st.integers(1, 40), st.none() | robots), max_size=3
    ).map(tuple),
    st.lists(st.integers(1, 300), max_size=2).map(tuple),
    st.lists(st.tuples(st.integers(0, 300), st.integers(1, 30)), max_size=1).map(tuple),
    st.lists(st.tuples(st.integers(0, 300), goal_requests()), max_size=3).map(tuple),
    st.booleans(),
    st.integers(0, 2**16),
)


def run_episode(ep: Episode) -> list[TickOutput]:
    from controller.core.kinematics import Pose2
    from tests.controller.sim import KinematicPlant

    poses = {rid: Pose2(F.placement(rid).x, F.placement(rid).y + 0.5, 0.2) for rid in F.robots}
    sigma = (1e-3, 3.5e-3) if ep.noise else (0.0, 0.0)

    def new_plant(session: int) -> KinematicPlant:
        return KinematicPlant(
            poses, sigma_pos_m=sigma[0], sigma_theta_rad=sigma[1], seed=ep.seed, session=session
        )

    plant = new_plant(1)
    ctl = Controller(CFG, F, builtin_table(), session=4)
    outs = []
    for k in range(ep.ticks):
        if k in ep.restarts:
            plant = new_plant(plant.session + 1)
        for at, rid, gamma in ep.faults:
            if at == k:
                plant.robots[rid].gamma = gamma
        states = plant.states()
        for start, length, who in ep.drops:
            if start <= k < start + length:
                states = tuple(s for s in states if who is not None and s.robot != who)
        alive = not any(a <= k < a + n for a, n in ep.dead)
        reqs = tuple(r for at, r in ep.requests if at == k)
        out = ctl.step(TickInput(k, k * 0.01, states, plant_alive=alive, requests=reqs))
        outs.append(out)
        plant.receive(out.commands)
        plant.advance()
    return outs


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(episodes)
def test_closed_loop_episodes_are_safe_and_deterministic(ep: Episode) -> None:
    outs = run_episode(ep)
    faulty = {rid for at, rid, gamma in ep.faults if gamma > 0 and at < ep.ticks}
    for out in outs:
        for c in out.commands:
            assert LIM.within_speed(c.twist.v, c.twist.w)
        for e in out.events:
            assert e.trigger is not None and e.reason.startswith(f"{e.trigger.value}: ")
            if e.trigger is Trigger.CONTACT:  # a notice: the mode stays
                assert e.from_mode is e.to_mode
            else:
                assert (e.from_mode, e.trigger, e.to_mode) in TABLE
            # lost states, restarts and dead plants are not faults
            assert e.to_mode is not Mode.DETECTED or e.robot in faulty
    assert run_episode(ep) == outs

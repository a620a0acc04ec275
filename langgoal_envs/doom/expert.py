"""A scripted expert that walks to the mission's target using the true positions.

It proves that episodes are solvable and gives demonstrations. Use it as any
agent::

    expert = DoomExpert()
    expert.bind(env)          # the env as made by gymnasium.make
    obs, info = env.reset(seed=0)
    expert.reset()
    action = expert.act(obs)

Plan: go for the target not yet reached whose order of legs is cheapest
(compositions: either part first), heading for a solid target's nearest
face middle (only there is it within the 40-unit reach distance) or a
pickup's reach circle. If the straight path would touch another
object's reach square (with a margin) or a reached solid object, follow the
cheapest clear path (walking plus turning, in steps) of the visibility graph
over those squares' corners, narrowing the margin only when it closes every
passage. Control: a lookahead through an exact model of Doom's walking
physics (friction 0.90625 and thrust 0.78125 per tic, measured) picks the
action whose simulated steps, momentum included, end within reach of no
other object and get closest to the next corner or the target; when the
agent is stuck turning on the spot it considers "turn k times, then walk"
instead. Success (``python -m langgoal_envs.doom.expert``, 100 episodes,
seeds 10000-10099, the rooms of the original's rules): see the README's
ViZDoom section; ``tests/test_doom_expert.py`` requires >= 95% on every env.
"""

from __future__ import annotations

import heapq
import math
from typing import Any

import gymnasium as gym

from langgoal_envs.doom.env import FORWARD, TURN_DEGREES_PER_TIC, TURN_LEFT, TURN_RIGHT
from langgoal_envs.doom.game import FRICTION, THRUST
from langgoal_envs.doom.objects import OBJECTS, PLAYER_RADIUS

#: Extra clearance (map units) kept from other objects' reach squares.
#: Per placement mode: in a row the squares nearly touch and threading between them needs a wide
#: margin; in random rooms a narrower one saves detours (measured: both >= 95% success).
CLEARANCE = {"easy": 14.0, "medium": 14.0, "hard": 2.0}
#: Narrower clearances the planner falls back to when the wide one closes every passage.
FALLBACK_CLEARANCES = (6.0, 2.0)
#: Corner nodes sit this much further out than the inflated squares.
CORNER_OFFSET = 4.0
#: A leg is replanned once it passes this close to a reach square (hysteresis below CLEARANCE).
BLOCKED_CLEARANCE = 3.0
#: A waypoint counts as passed within this distance.
WAYPOINT_TOLERANCE = 28.0
#: The expert aims this far inside the target's reach circle, at its point nearest the agent.
AIM_DEPTH = 10.0
#: A solid target is aimed at in front of the middle of its face nearest the agent, this far from
#: its centre: the player stops at 32 along an axis, and only near a face's middle is it within 40.
FACE_AIM = 34.0
WALL_CLEARANCE = 20.0
#: Margin (map units) the lookahead keeps, where a step ends, from other objects' reach circles.
SAFETY = 2.0
#: Walking speed per step used to estimate steps to go (map units, 5-tic steps near top speed).
WALK_SPEED = 38.0
#: Steps of coasting appended to each lookahead (momentum check) and the weight of heading error.
COAST_STEPS = 2
#: Longest "turn, then walk" primitive the lookahead tries (10 turns: about 180 degrees).
MAX_TURNS = 10
HEADING_WEIGHT = 6


def swept_entry(x0: float, y0: float, x1: float, y1: float, ox: float, oy: float, half: float) -> float | None:
    """Fraction of the move (x0, y0) -> (x1, y1) at which the player enters the square of half-side ``half``
    around (ox, oy), or ``None`` if it never does (Liang-Barsky clipping)."""
    t0, t1 = 0.0, 1.0
    for p, q in ((x0 - x1, x0 - (ox - half)), (x1 - x0, (ox + half) - x0), (y0 - y1, y0 - (oy - half)), (y1 - y0, (oy + half) - y0)):
        if p == 0.0:
            if q < 0.0:
                return None
        else:
            r = q / p
            if p < 0.0:
                t0 = max(t0, r)
            else:
                t1 = min(t1, r)
            if t0 > t1:
                return None
    return t0


class DoomExpert:
    """Scripted expert for the Doom rooms: ``bind(env)``, ``reset()``, ``act(observation) -> action``."""

    def __init__(self) -> None:
        self.env: Any = None
        self._waypoint: tuple[float, float] | None = None
        self._goal: int | None = None
        self._history: list[tuple[float, float]] = []

    def bind(self, env: gym.Env) -> "DoomExpert":
        """Attach to an env (wrapped or not); the expert reads ``env.unwrapped``'s true positions."""
        from langgoal_envs.doom.env import DoomRoomEnv

        if not isinstance(env.unwrapped, DoomRoomEnv):
            raise TypeError(f"DoomExpert needs a LangGoal Doom env, got {type(env.unwrapped).__name__}")
        self.env = env
        return self

    def reset(self) -> None:
        """Forget the plan (call after each ``env.reset``)."""
        self._waypoint, self._goal = None, None
        self._history: list[tuple[float, float]] = []

    # ------------------------------------------------------------- planning
    def _obstacles(self, goal: int, clearance: float | None = None) -> list[tuple[float, float, float]]:
        """Squares (x, y, half side) to keep out of: unreached objects' reach squares, reached solid objects."""
        core = self.env.unwrapped
        if clearance is None:
            clearance = CLEARANCE[core.mode]
        out = []
        for i, (ox, oy, half) in enumerate(core._boxes):
            if i == goal:
                continue
            if i not in core._reached:
                out.append((ox, oy, half + clearance))
            elif OBJECTS[core.room.objects[i]].solid:
                out.append((ox, oy, PLAYER_RADIUS + OBJECTS[core.room.objects[i]].radius - 1.0))
        return out

    @staticmethod
    def _clear(a: tuple[float, float], b: tuple[float, float], obstacles: list[tuple[float, float, float]]) -> bool:
        return all(swept_entry(*a, *b, ox, oy, half) is None for ox, oy, half in obstacles)

    def _plan(self, pos: tuple[float, float], goal: int) -> tuple[float, float] | None:
        """``None`` to go straight to ``goal``, else the next corner of the cheapest clear path.

        Tries the full clearance first, then narrower ones when inflated squares close every passage.
        """
        for clearance in (CLEARANCE[self.env.unwrapped.mode], *FALLBACK_CLEARANCES):
            found, waypoint = self._plan_with(pos, goal, clearance)
            if found:
                return waypoint
        return None  # boxed in: head straight for it

    def _plan_with(self, pos: tuple[float, float], goal: int, clearance: float) -> tuple[bool, tuple[float, float] | None]:
        core = self.env.unwrapped
        target = self._aim(pos, goal)
        # Squares the agent already stands in (inflated) shrink to the bare reach square so that it can leave.
        obstacles = [(ox, oy, h if not (abs(pos[0] - ox) <= h and abs(pos[1] - oy) <= h) else h - clearance)
                     for ox, oy, h in self._obstacles(goal, clearance)]
        if self._clear(pos, target, obstacles):
            return True, None
        side = core.room_side
        nodes = [pos, target]
        for ox, oy, half in obstacles:
            h = half + CORNER_OFFSET
            for dx, dy in ((-h, -h), (-h, h), (h, -h), (h, h)):
                c = (ox + dx, oy + dy)
                if all(WALL_CLEARANCE <= v <= side - WALL_CLEARANCE for v in c):
                    nodes.append(c)
        # Dijkstra over clear segments from the agent (node 0) to the target (node 1). Costs are in steps:
        # walking at WALK_SPEED plus turning at the nodes (the heading of each node's best path is kept).
        x, y, heading = core.agent_pose
        step_turn = TURN_DEGREES_PER_TIC * core.tics
        dist = {0: 0.0}
        facing = {0: heading}
        previous: dict[int, int] = {}
        todo = [(0.0, 0)]
        done = set()
        while todo:
            d, u = heapq.heappop(todo)
            if u in done:
                continue
            done.add(u)
            if u == 1:
                break
            for v in range(1, len(nodes)):
                if v in done:
                    continue
                bearing = math.degrees(math.atan2(nodes[v][1] - nodes[u][1], nodes[v][0] - nodes[u][0]))
                turn = max(0.0, abs(_angle_diff(bearing, facing[u])) - step_turn / 2) / step_turn
                nd = d + math.dist(nodes[u], nodes[v]) / WALK_SPEED + turn
                if nd < dist.get(v, math.inf) and self._clear(nodes[u], nodes[v], obstacles):
                    dist[v], previous[v], facing[v] = nd, u, bearing
                    heapq.heappush(todo, (nd, v))
        if 1 not in previous:
            return False, None
        path = [1]
        while previous[path[-1]] != 0:
            path.append(previous[path[-1]])
        for v in reversed(path):  # the first node not already passed
            if v == 1:
                return True, None
            if math.dist(pos, nodes[v]) >= WAYPOINT_TOLERANCE:
                return True, nodes[v]
        return True, None

    def _aim(self, pos: tuple[float, float], goal: int) -> tuple[float, float]:
        """Where to head for the goal: a solid one's nearest face middle, else its reach circle's nearest point."""
        core = self.env.unwrapped
        gx, gy, reach = core._boxes[goal]
        dx, dy = pos[0] - gx, pos[1] - gy
        if OBJECTS[core.room.objects[goal]].solid:
            near = (gx + math.copysign(FACE_AIM, dx), gy) if abs(dx) >= abs(dy) else (gx, gy + math.copysign(FACE_AIM, dy))
        else:
            d = math.hypot(dx, dy)
            h = reach - AIM_DEPTH
            near = (gx + dx * h / d, gy + dy * h / d) if d > h else pos
        for ox, oy, oh in self._obstacles(goal):
            if abs(near[0] - ox) <= oh and abs(near[1] - oy) <= oh:
                return gx, gy  # the near edge is crowded: aim at the centre
        return near

    def _pick_goal(self, pos: tuple[float, float], heading: float) -> int:
        """The unreached target to go for: the cheaper order of legs (distance and turning, in steps)."""
        core = self.env.unwrapped
        left = [t for t in core.room.targets if t not in core._reached]
        if not left:
            return core.room.targets[-1]

        def leg(a: tuple[float, float], h: float, t: int) -> tuple[float, float]:
            gx, gy, _ = core._boxes[t]
            bearing = math.degrees(math.atan2(gy - a[1], gx - a[0]))
            return math.dist(a, (gx, gy)) / 40.0 + abs(_angle_diff(bearing, h)) / 17.6, bearing

        def cost(order: tuple[int, ...]) -> float:
            total, a, h = 0.0, pos, heading
            for t in order:
                c, h = leg(a, h, t)
                total, a = total + c, core._boxes[t][:2]
            return total

        orders = [(t, *[u for u in left if u != t]) for t in left]
        return min(orders, key=cost)[0]

    # -------------------------------------------------------------- acting
    def _rollout(self, x: float, y: float, vx: float, vy: float, heading: float, actions: tuple[int, ...]):
        """Simulate Doom's walking physics tic by tic: visited points and the end state.

        Walls and solid objects stop the velocity component that would enter
        them; a move into a solid object falls back to the move along y alone,
        then along x alone, as Doom's does.
        """
        core = self.env.unwrapped
        turn = TURN_DEGREES_PER_TIC
        lo, hi = PLAYER_RADIUS, core.room_side - PLAYER_RADIUS
        solids = self._solids

        def blocked(px: float, py: float) -> bool:
            return any(abs(px - ox) < h and abs(py - oy) < h for ox, oy, h in solids)

        points = []
        for a in actions:
            for _ in range(core.tics):
                if a == TURN_LEFT:
                    heading += turn
                elif a == TURN_RIGHT:
                    heading -= turn
                else:
                    r = math.radians(heading)
                    vx, vy = vx + THRUST * math.cos(r), vy + THRUST * math.sin(r)
                nx, ny = x + vx, y + vy
                if blocked(nx, ny):
                    # Doom's fallback when a thing blocks the move: the move along y alone, else along x alone.
                    if not blocked(x, ny):
                        nx, vx = x, 0.0
                    elif not blocked(nx, y):
                        ny, vy = y, 0.0
                    else:
                        nx, ny, vx, vy = x, y, 0.0, 0.0
                if not lo <= nx <= hi:
                    nx, vx = min(max(nx, lo), hi), 0.0
                if not lo <= ny <= hi:
                    ny, vy = min(max(ny, lo), hi), 0.0
                x, y = nx, ny
                vx, vy = vx * FRICTION, vy * FRICTION
                points.append((x, y))
        return points, (x, y, vx, vy, heading)

    @staticmethod
    def _candidates(with_turns: bool) -> list[tuple[int, ...]]:
        """Action sequences the lookahead compares: all pairs, or when stuck (turning on the spot) only
        "turn k times, then walk", so that the agent leaves the spot."""
        if not with_turns:
            return [(a, b) for a in (FORWARD, TURN_LEFT, TURN_RIGHT) for b in (FORWARD, TURN_LEFT, TURN_RIGHT)]
        return [(FORWARD, FORWARD)] + [(turn,) * k + (FORWARD,) * 2 for turn in (TURN_LEFT, TURN_RIGHT)
                                       for k in range(1, MAX_TURNS + 1)]

    def act(self, observation: Any = None) -> int:
        """The next action (0 turn_left, 1 turn_right, 2 forward); the observation is not needed.

        Lookahead through a model of Doom's walking physics: of every action
        pair and every "turn k times, then walk" sequence (each followed by
        coasting, to account for momentum), the first action of the sequence
        whose simulated path enters no other object's reach square and either
        reaches the goal soonest or leaves the fewest estimated steps to the
        current aim point (steps used + distance / walking speed + heading
        error / turn step).
        """
        if self.env is None:
            raise RuntimeError("DoomExpert.act before bind(env)")
        core = self.env.unwrapped
        x, y, heading = core.agent_pose
        vx, vy = core.engine.velocity()
        pos = (x, y)
        goal = self._pick_goal(pos, heading)
        aim = self._waypoint if self._waypoint is not None else self._aim(pos, goal)
        # Replan when the goal changes, a waypoint is passed, or the current leg got blocked (drift).
        if (goal != self._goal or (self._waypoint is not None and math.dist(pos, self._waypoint) < WAYPOINT_TOLERANCE)
                or not self._clear(pos, aim, self._obstacles(goal, BLOCKED_CLEARANCE))):
            self._goal, self._waypoint = goal, self._plan(pos, goal)
        tx, ty = self._waypoint if self._waypoint is not None else self._aim(pos, goal)
        gx, gy, greach = core._boxes[goal]
        tics = core.tics
        others = [b for i, b in enumerate(core._boxes) if i != goal and i not in core._reached]
        step_turn = TURN_DEGREES_PER_TIC * core.tics
        self._solids = [(ox, oy, PLAYER_RADIUS + OBJECTS[c].radius) for c, (ox, oy) in zip(core.room.objects, core.room.positions)
                        if OBJECTS[c].solid]
        last = len([t for t in core.room.targets if t not in core._reached]) <= 1
        stuck = len(self._history) >= 4 and math.dist(self._history[-4], pos) < 1.0
        self._history.append(pos)
        best, best_cost = FORWARD, math.inf
        for plan in self._candidates(with_turns=stuck):
            points, _ = self._rollout(x, y, vx, vy, heading, plan + (TURN_LEFT,) * COAST_STEPS)
            main = len(plan) * core.tics
            cost, hit = None, None
            for k, (px, py) in enumerate(points):
                if (k + 1) % tics:
                    continue  # only where a step ends counts (the reach rule)
                if any(math.hypot(px - ox, py - oy) <= reach + SAFETY for ox, oy, reach in others):
                    cost = 1e6 - k  # unavoidable contact: as late as possible
                    break
                if hit is None and math.hypot(px - gx, py - gy) <= greach - 2:
                    hit = k
                    if last:
                        break
            if cost is None and hit is not None:
                cost = -1e3 + hit / core.tics
            if cost is None:
                ex, ey = points[main - 1]
                eh = heading + step_turn * (plan.count(TURN_LEFT) - plan.count(TURN_RIGHT))
                error = abs(_angle_diff(math.degrees(math.atan2(ty - ey, tx - ex)), eh))
                cost = (len(plan) + math.dist((ex, ey), (tx, ty)) / WALK_SPEED
                        + HEADING_WEIGHT * max(0.0, error - step_turn / 2) / step_turn)
            if cost < best_cost:
                best, best_cost = plan[0], cost
        return best


def _angle_diff(a: float, b: float) -> float:
    """a - b wrapped to (-180, 180] degrees."""
    return (a - b + 180.0) % 360.0 - 180.0


def success(env_id: str, episodes: int = 100, first_seed: int = 10_000) -> tuple[int, int]:
    """(episodes the expert completes, longest episode in steps) over seeds ``first_seed ...``."""
    import langgoal_envs  # noqa: F401  (registers the ids)

    env = gym.make(env_id)
    expert = DoomExpert().bind(env)
    successes, longest = 0, 0
    try:
        for seed in range(first_seed, first_seed + episodes):
            obs, info = env.reset(seed=seed)
            expert.reset()
            while True:
                obs, _, terminated, truncated, info = env.step(expert.act(obs))
                if terminated or truncated:
                    break
            successes += bool(info["success"])
            longest = max(longest, int(info["step"]))
    finally:
        env.close()
    return successes, longest


def main(argv: list[str] | None = None) -> int:
    """``python -m langgoal_envs.doom.expert [--episodes N] [--first-seed S] [--envs ID ...]``: success per env."""
    import argparse

    import langgoal_envs

    parser = argparse.ArgumentParser(prog="python -m langgoal_envs.doom.expert", description="The scripted expert's success.")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per env (default 100)")
    parser.add_argument("--first-seed", type=int, default=10_000, help="reset seed of the first episode (default 10000)")
    parser.add_argument("--envs", nargs="+", default=list(langgoal_envs.DOOM_ENVS), help="env ids (default: every Doom env)")
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1 (got {args.episodes})")
    for env_id in args.envs:
        won, longest = success(env_id, args.episodes, args.first_seed)
        print(f"{env_id:<28} {won}/{args.episodes} = {won / args.episodes:.0%}  (longest episode {longest} steps)", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

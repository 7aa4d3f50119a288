#!/usr/bin/env python3
"""Generate tests/fixtures/mountain_car_gymnasium.csv: reference Mountain Car
trajectories recorded from gymnasium's ``MountainCar-v0``.

The Rust test ``tests/mountain_car_reference.rs`` replays every episode's
actions through ``horde_mountain_car::MountainCar`` and compares each step's
state, reward and termination flag with the rows written here.

Requirements (the versions this fixture was generated with)::

    pip install gymnasium==1.4.0 numpy==2.4.6

Run from the workspace root::

    python3 tests/scripts/make_mountain_car_fixture.py

What is recorded
----------------
* We step ``env.unwrapped`` (no ``TimeLimit`` wrapper, no float32 casts in the
  state) and record the float64 internal state ``env.unwrapped.state`` after
  each step, printed with 17 significant digits so that the decimal text
  round-trips to the exact double. (The observation gymnasium *returns* is a
  float32 copy and would lose precision.)
* The start state is fixed to (-0.5, 0), the paper's start, by assigning
  ``env.unwrapped.state`` after ``reset`` (gymnasium samples the position from
  U[-0.6, -0.4]).
* ``goal_position``/``goal_velocity`` are per-episode columns. The paper's
  task uses goal 0.6 and no velocity condition: gymnasium always checks
  ``velocity >= goal_velocity``, so for those episodes we set
  ``goal_velocity = -inf`` there and write an empty ``goal_velocity`` cell
  (meaning "no condition", ``goal_velocity = None`` in Rust). One episode
  keeps gymnasium's own defaults (goal 0.5, goal_velocity 0).

Episodes
--------
0, 1  seeded "sticky" random actions (a uniformly random action held for a
      uniformly random 5..39 steps), 600 steps, paper goal. Uniform random
      actions from (-0.5, 0) never gather enough energy to reach the left
      wall within a few hundred steps; held actions do. The script checks
      that these episodes hit the left wall (x = -1.2 with the velocity reset
      to 0) and fails otherwise.
2     the energy-pumping policy ``a = 2 if v >= 0 else 0``, paper goal, run
      until terminated (checked).
3     the mirror pumping policy ``a = 2 if v > 0 else 0`` (at v = 0 it pushes
      left first), paper goal, until terminated; it hits the left wall on its
      way (checked).
4     energy pumping with gymnasium's default goal (0.5, v >= 0), until
      terminated (checked).
5     seeded uniform random actions with gymnasium's default goal, 400 steps.
6     energy pumping with goal 0.6 and goal_velocity 0.07 (= max_speed): the
      car reaches x = 0.6 with v < 0.07, stays clipped at the right bound
      (only the left wall is inelastic, as in gymnasium) and keeps
      accelerating until the velocity clip at max_speed fires, which
      terminates the episode. This exercises the velocity clip and the
      goal_velocity condition (checked).

Columns: episode,step,action,position,velocity,reward,terminated,
goal_position,goal_velocity. ``step`` counts from 1; position/velocity are the
state *after* the step; ``terminated`` is 0/1.
"""

import csv
import math
import os
import sys

import gymnasium as gym
import numpy as np

START = (-0.5, 0.0)
OUT = os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "fixtures", "mountain_car_gymnasium.csv"
)


def fmt(x):
    """17 significant digits: enough to round-trip any double exactly."""
    return "%.17g" % float(x)


def run_episode(episode, policy, max_steps, goal_position, goal_velocity, rows):
    """Run one episode; append its rows; return (hit_wall, terminated, hit_max_speed)."""
    env = gym.make("MountainCar-v0")
    env.reset(seed=episode)
    u = env.unwrapped
    u.goal_position = goal_position
    u.goal_velocity = -math.inf if goal_velocity is None else goal_velocity
    u.state = np.array(START, dtype=np.float64)
    hit_wall = False
    hit_max_speed = False
    terminated = False
    for step in range(1, max_steps + 1):
        position, velocity = u.state
        action = int(policy(float(position), float(velocity)))
        _obs, reward, terminated, truncated, _info = u.step(action)
        assert not truncated
        position, velocity = (float(c) for c in u.state)
        if position == u.min_position and velocity == 0.0:
            hit_wall = True
        if abs(velocity) == u.max_speed:
            hit_max_speed = True
        rows.append(
            [
                episode,
                step,
                action,
                fmt(position),
                fmt(velocity),
                fmt(reward),
                int(bool(terminated)),
                repr(float(goal_position)),
                "" if goal_velocity is None else repr(float(goal_velocity)),
            ]
        )
        if terminated:
            break
    env.close()
    return hit_wall, bool(terminated), hit_max_speed


def random_policy(seed):
    rng = np.random.default_rng(seed)
    return lambda _x, _v: rng.integers(0, 3)


def sticky_random_policy(seed):
    rng = np.random.default_rng(seed)
    held = {"action": 1, "left": 0}

    def policy(_x, _v):
        if held["left"] == 0:
            held["action"] = int(rng.integers(0, 3))
            held["left"] = int(rng.integers(5, 40))
        held["left"] -= 1
        return held["action"]

    return policy


def pump(_x, v):
    return 2 if v >= 0 else 0


def pump_left_first(_x, v):
    return 2 if v > 0 else 0


def main():
    rows = []
    r = [
        run_episode(0, sticky_random_policy(0), 600, 0.6, None, rows),
        run_episode(1, sticky_random_policy(5), 600, 0.6, None, rows),
        run_episode(2, pump, 10_000, 0.6, None, rows),
        run_episode(3, pump_left_first, 10_000, 0.6, None, rows),
        run_episode(4, pump, 10_000, 0.5, 0.0, rows),
        run_episode(5, random_policy(7), 400, 0.5, 0.0, rows),
        run_episode(6, pump, 10_000, 0.6, 0.07, rows),
    ]
    for i, (wall, term, vmax) in enumerate(r):
        print(f"episode {i}: left wall {wall}, terminated {term}, |v| = max_speed {vmax}",
              file=sys.stderr)
    if not (r[0][0] and r[1][0] and r[3][0]):
        sys.exit("episodes 0, 1 and 3 must hit the left wall: choose other seeds")
    if not (r[2][1] and r[3][1] and r[4][1] and r[6][1]):
        sys.exit("an energy-pumping episode did not terminate")
    if not r[6][2]:
        sys.exit("episode 6 must reach the velocity clip")
    with open(OUT, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(
            [
                "episode",
                "step",
                "action",
                "position",
                "velocity",
                "reward",
                "terminated",
                "goal_position",
                "goal_velocity",
            ]
        )
        w.writerows(rows)
    print(f"wrote {len(rows)} rows to {os.path.normpath(OUT)}", file=sys.stderr)


if __name__ == "__main__":
    main()

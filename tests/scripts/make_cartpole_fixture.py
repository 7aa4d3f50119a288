#!/usr/bin/env python3
"""Generate tests/fixtures/cartpole_gymnasium.csv: reference Cart-Pole
trajectories from gymnasium's ``CartPole-v1`` equations, run with this task's
constants.

The Rust test ``tests/cartpole_reference.rs`` replays every episode's actions
through ``horde_cartpole::CartPole`` with the analytic backend (built from a
TOML string, the path a config takes) and compares every state.

Requirements (the versions this fixture was generated with)::

    pip install gymnasium==1.4.0 numpy==2.4.6

Run from the workspace root::

    python3 tests/scripts/make_cartpole_fixture.py

What is recorded
----------------
* We step ``env.unwrapped`` (no ``TimeLimit`` wrapper) and record the float64
  internal state ``env.unwrapped.state`` after each step with 17 significant
  digits (the returned observation is a float32 copy).
* gymnasium's own failure thresholds (12 degrees, |x| > 2.4) are set to
  infinity so that it never stops early: its ``terminated`` flag is ignored.
  The paper's failure (|theta| > pi/4) is a column computed here, and the
  Rust test checks that the environment terminates on the first such step.
  gymnasium has no track sides; every episode keeps |x| < 4 (checked), so
  the soft sides of the Rust environment never act.
* The start state is assigned to ``env.unwrapped.state`` after ``reset``.
* gymnasium's constants are BSA's (g = 9.8, cart 1.0, pole 0.1, half-length
  0.5, force 10, tau 0.02), which are this task's defaults. Episode 4 changes
  every one of them (and gymnasium's derived ``total_mass`` and
  ``polemass_length``) to check that each parameter is wired.

Episodes
--------
0  euler, seeded uniform random actions from (0, 0, 0.05, 0), 120 steps
   (the pole falls past pi/4 and swings on: the equations hold at any angle)
1  euler, the balancing rule ``right if theta + 0.5*theta_dot > 0``, from
   (0.3, 0, -0.1, 0.2), 500 steps (checked: never past pi/4)
2  semi_implicit_euler, seeded random actions from gymnasium's own random
   start (``reset(seed=2)``, uniform in [-0.05, 0.05]^4), 120 steps
3  semi_implicit_euler, the balancing rule, from (0, 0, 0.02, 0), 500 steps
4  euler, other constants (g = 9.81, cart 0.7, pole 0.25, half-length 0.8,
   force 6, tau 0.01), seeded random actions from (0, 0.1, -0.03, 0), 150 steps

Columns: episode,step,integrator,gravity,cart_mass,pole_mass,half_length,
force_magnitude,tau,action,x,x_dot,theta,theta_dot,failed. Step 0 is the
start state (action empty); ``failed`` is 1 when |theta| > pi/4.
"""

import csv
import math
import os
import sys

import gymnasium as gym
import numpy as np

OUT = os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "..", "fixtures", "cartpole_gymnasium.csv"
)
BSA = dict(gravity=9.8, cart_mass=1.0, pole_mass=0.1, half_length=0.5, force_magnitude=10.0, tau=0.02)


def fmt(x):
    """17 significant digits: enough to round-trip any double exactly."""
    return "%.17g" % float(x)


def run_episode(episode, integrator, params, start, policy, steps, rows):
    env = gym.make("CartPole-v1")
    env.reset(seed=episode)
    u = env.unwrapped
    u.kinematics_integrator = integrator
    u.gravity = params["gravity"]
    u.masscart = params["cart_mass"]
    u.masspole = params["pole_mass"]
    u.total_mass = u.masspole + u.masscart
    u.length = params["half_length"]
    u.polemass_length = u.masspole * u.length
    u.force_mag = params["force_magnitude"]
    u.tau = params["tau"]
    u.theta_threshold_radians = math.inf
    u.x_threshold = math.inf
    if start is not None:
        u.state = np.array(start, dtype=np.float64)
    common = [episode, None, integrator] + [repr(float(params[k])) for k in
                                           ("gravity", "cart_mass", "pole_mass", "half_length",
                                            "force_magnitude", "tau")]

    def row(step, action):
        s = [float(c) for c in u.state]
        r = list(common)
        r[1] = step
        failed = int(abs(s[2]) > math.pi / 4)
        rows.append(r + ["" if action is None else action] + [fmt(c) for c in s] + [failed])
        return s, failed

    s, _ = row(0, None)
    ever_failed = False
    max_abs_x = abs(s[0])
    for step in range(1, steps + 1):
        action = int(policy(s))
        u.step(action)
        s, failed = row(step, action)
        ever_failed |= bool(failed)
        max_abs_x = max(max_abs_x, abs(s[0]))
    env.close()
    if max_abs_x >= 4.0:
        sys.exit(f"episode {episode} reaches |x| = {max_abs_x} >= 4: the soft sides would act")
    return ever_failed


def random_policy(seed):
    rng = np.random.default_rng(seed)
    return lambda _s: rng.integers(0, 2)


def balance(s):
    return 1 if s[2] + 0.5 * s[3] > 0 else 0


def main():
    rows = []
    other = dict(gravity=9.81, cart_mass=0.7, pole_mass=0.25, half_length=0.8, force_magnitude=6.0, tau=0.01)
    failed = [
        run_episode(0, "euler", BSA, (0.0, 0.0, 0.05, 0.0), random_policy(0), 120, rows),
        run_episode(1, "euler", BSA, (0.3, 0.0, -0.1, 0.2), balance, 500, rows),
        run_episode(2, "semi-implicit-euler", BSA, None, random_policy(2), 120, rows),
        run_episode(3, "semi-implicit-euler", BSA, (0.0, 0.0, 0.02, 0.0), balance, 500, rows),
        run_episode(4, "euler", other, (0.0, 0.1, -0.03, 0.0), random_policy(4), 150, rows),
    ]
    print(f"episodes that pass pi/4: {[i for i, f in enumerate(failed) if f]}", file=sys.stderr)
    if failed[1] or failed[3]:
        sys.exit("a balancing episode dropped the pole")
    if not (failed[0] and failed[2]):
        sys.exit("episodes 0 and 2 must drop the pole (choose other seeds)")
    with open(OUT, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["episode", "step", "integrator", "gravity", "cart_mass", "pole_mass", "half_length",
                    "force_magnitude", "tau", "action", "x", "x_dot", "theta", "theta_dot", "failed"])
        w.writerows(rows)
    print(f"wrote {len(rows)} rows to {os.path.normpath(OUT)}", file=sys.stderr)


if __name__ == "__main__":
    main()

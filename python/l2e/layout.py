"""The observation layout of every L2E environment and policy, in one place.

All numbers are float32. ``D`` is the plan state width, ``L`` the plan length
(``plan.length`` in the run config), ``A`` the action width.

Environment observation (``obs["observation"]``, the actor's observation)
    push-basic, push-obstacle (10): finger x, y, z (z relative to the table
    frame origin 0.5, so 0.14 at the start), box centre x, y, z (absolute,
    0.65 at rest), box orientation quaternion w, x, y, z.
    maze (2): position x, y in [0, 1]^2.

Observation and goal spaces are bounded: pushing entries in [-10, 10] (the
floor under the table is 10 x 10, the finger stays within |x|, |y| < 1.7, the
quaternion within [-1, 1]), the maze's in [0, 1].

Plan state (one row of ``info["plan"]``, shape ``L x D``; also the state-wide
achieved goal the FV-RS reward reads, ``Session.achieved_state()``)
    pushing (D = 6): finger x, y, relative z, box x, y, z.
    maze (D = 2): x, y.

Goals (``obs["achieved_goal"]``, ``obs["desired_goal"]``)
    pushing (3): box x, y, z (state entries 3..6); maze (2): x, y.
    ``achieved_goal`` is the current one; ``desired_goal`` the goal part of the
    plan's last state (the same for every step of an episode). Success (and the HER reward) compares x, y only: within
    0.1 for pushing, 0.05 for the maze.

Action (``action_space``, A = 3 pushing, 2 maze)
    The policy's squashed action in [-1, 1]^A, as the learner and the replay
    store it; the environment receives ``0.1 * a`` (finger or point
    displacement), clipped to +-0.1 before and after the action noise.

Policy input (``info["policy_obs"]``, what the actor's policy sees;
``l2e.policy.load(...)`` takes it)
    ``observation`` followed by the condition:
    L2E configs (``replay.strategy`` bias, uniform, ...): the plan encoding
      (``info["plan_encoding"]``):
      - ``analytical`` (pushing): box start x, y, box goal x, y, then each
        intermediate box keyframe x, y (obstacle pushing has one: 6 numbers);
        with ``env.random_finger_start`` the finger start x, y comes first;
      - ``none`` (the maze): the whole plan flattened row-major, L * D numbers.
    HER configs (``replay.strategy = "her-future"`` ...): the goal (box x, y, z
      or maze x, y), or with ``plan.subgoals`` the current planned subgoal.
    Published widths: push-basic 10 + 4 = 14, push-obstacle 10 + 6 = 16,
    maze 2 + 40 = 42.

Rewards
    ``reward`` (step, and ``compute_reward``): the goal-conditioned (HER)
    reward of the replay server, 1.0 when the achieved goal reaches the desired
    goal, else 0.0. ``info["plan_reward"]``: the FV-RS plan reward an L2E actor
    records, ``1`` on success, else ``c * exp(-d*^2 / (2 w^2)) * (o + k*/L)``
    (``reward.*`` keys), d* the distance of the state-wide achieved goal to the
    nearest plan state and k* that state's index.
"""

OBS_DIM = {"push-basic": 10, "push-obstacle": 10, "maze": 2}
STATE_DIM = {"push-basic": 6, "push-obstacle": 6, "maze": 2}
GOAL_DIM = {"push-basic": 3, "push-obstacle": 3, "maze": 2}
ACTION_DIM = {"push-basic": 3, "push-obstacle": 3, "maze": 2}
ACTION_LIMIT = 0.1

//! RRT* for the 2D maze (reference 4.3) on a bucket grid: the published sampling box, visible-nearest extension, rewiring, the checked goal edge, 20 states equally spaced by arc length.
//!
//! Each iteration draws a point per axis uniformly from start - D/2 to
//! start + 3D/2 (D = goal - start); a point outside the world or in an
//! obstacle adds nothing. The nearest vertex is the closest one whose
//! straight line to the point passes the published check (free points every
//! 0.05, [`maze_segment_free_sampled`]); the new vertex lies at most `step`
//! along that line. Its parent is the cheapest vertex within the rewiring
//! radius with a free edge, and then every vertex within the radius is
//! rewired through it when that is shorter.
//!
//! After all iterations, every vertex within `goal_radius` of the goal whose
//! edge to the goal is free is a goal connection (the published code does not
//! check that edge); the cheapest one whose whole path is free is the plan,
//! resampled to `len` states. No such connection: [`Error::NoPath`].
//!
//! "Free" for a tree edge (new edge, parent choice, rewiring, goal edge)
//! means it passes the published sampled check *and* the exact segment test
//! ([`maze_segment_free`]); the final path is verified with the exact test
//! once more before it is returned. Sampling alone lets short edges clip
//! obstacle corners, and the shortest paths hug exactly those corners:
//! checking only the final path exactly would turn about 7 % of random
//! mazes into "no path" (86 % planned instead of 92 %, 1000 random mazes),
//! while checking every edge exactly keeps the published success rate. The
//! line from the nearest vertex to the random point uses only the published
//! check. The resampled states lie on the path, but a chord between two
//! states on either side of a path vertex may cut an obstacle's corner.

use crate::densify::resample;
use crate::error::{Error, Result};
use crate::grid::{Grid, dist};
use l2e_core::geometry::{Rect, maze_point_free, maze_segment_free, maze_segment_free_sampled};
use l2e_core::{Plan, Scenario};
use rand::Rng;

/// Most obstacles a maze problem may have.
pub const MAX_OBSTACLES: usize = 64;

/// RRT* parameters; [`RrtParams::PUBLISHED`] are the reference's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RrtParams {
    /// Iterations (random draws).
    pub iterations: usize,
    /// Longest new edge.
    pub step: f32,
    /// Spacing of the points the straight-line check tests.
    pub resolution: f32,
    /// Rewiring radius.
    pub rewire_radius: f32,
    /// Vertices within this of the goal may join it.
    pub goal_radius: f32,
}

impl RrtParams {
    /// 500 iterations, step 0.1, checks every 0.05, rewiring radius 0.05, goal radius 0.1.
    pub const PUBLISHED: RrtParams = RrtParams {
        iterations: 500,
        step: 0.1,
        resolution: 0.05,
        rewire_radius: 0.05,
        goal_radius: 0.1,
    };
}

impl Default for RrtParams {
    fn default() -> Self {
        RrtParams::PUBLISHED
    }
}

/// Start, goal and obstacles of a maze problem.
#[derive(Debug, Clone, PartialEq)]
pub struct MazeProblem {
    /// Start x, y.
    pub start: [f32; 2],
    /// Goal x, y.
    pub goal: [f32; 2],
    /// The episode's obstacles.
    pub obstacles: Vec<Rect>,
}

impl MazeProblem {
    /// Checks that every number is finite, start and goal lie in [0, 1]^2
    /// outside every obstacle, and there are at most [`MAX_OBSTACLES`]
    /// obstacles. Fields are named as in the protocol (`start_x`, `goal`,
    /// `obstacles[2].x0`).
    pub fn validate(&self) -> Result<()> {
        if self.obstacles.len() > MAX_OBSTACLES {
            return Err(Error::invalid(
                "obstacles",
                format!(
                    "{} obstacles, at most {MAX_OBSTACLES} allowed",
                    self.obstacles.len()
                ),
            ));
        }
        for (i, r) in self.obstacles.iter().enumerate() {
            check_corners_finite("obstacles", i, [r.x0, r.y0, r.x1, r.y1])?;
        }
        for (name, p) in [("start", self.start), ("goal", self.goal)] {
            for (axis, v) in ["x", "y"].iter().zip(p) {
                if !v.is_finite() {
                    return Err(Error::invalid(
                        format!("{name}_{axis}"),
                        "not a finite number",
                    ));
                }
                if !(0.0..=1.0).contains(&v) {
                    return Err(Error::invalid(
                        format!("{name}_{axis}"),
                        format!("{v} is outside the maze world [0, 1]"),
                    ));
                }
            }
            if let Some(i) = self.obstacles.iter().position(|r| r.contains(p)) {
                return Err(Error::invalid(
                    name,
                    format!("({}, {}) is inside obstacle {i}", p[0], p[1]),
                ));
            }
        }
        Ok(())
    }
}

/// Checks that obstacle `i`'s corners `[x0, y0, x1, y1]` are finite, naming
/// the first that is not `{list}[{i}].x0` (one check for the protocol's
/// rectangles, as the request gives them, and the planner's own).
pub(crate) fn check_corners_finite(list: &str, i: usize, corners: [f32; 4]) -> Result<()> {
    for (name, v) in ["x0", "y0", "x1", "y1"].into_iter().zip(corners) {
        if !v.is_finite() {
            return Err(Error::invalid(
                format!("{list}[{i}].{name}"),
                "not a finite number",
            ));
        }
    }
    Ok(())
}

/// An RRT* plan with the tree path it was resampled from.
#[derive(Debug, Clone, PartialEq)]
pub struct MazePlan {
    /// The `len` resampled states (2-D).
    pub plan: Plan,
    /// The path through the tree: start, vertices, goal.
    pub path: Vec<[f32; 2]>,
}

/// Plans `problem` with the published parameters and resamples the path to `len >= 2` states.
pub fn plan<R: Rng + ?Sized>(problem: &MazeProblem, len: usize, rng: &mut R) -> Result<MazePlan> {
    plan_with(&RrtParams::PUBLISHED, problem, len, rng)
}

/// The search tree: vertices in a grid, parents, costs from the start, and
/// children as first-child / next-sibling lists (for pushing cost changes
/// down after a rewire).
struct Tree {
    grid: Grid,
    parent: Vec<u32>,
    cost: Vec<f32>,
    first_child: Vec<u32>,
    next_sibling: Vec<u32>,
    stack: Vec<u32>,
}

const NONE: u32 = u32::MAX;

impl Tree {
    fn new(root: [f32; 2], cell: f32, capacity: usize) -> Self {
        let mut grid = Grid::new(cell);
        grid.insert(root);
        let mut t = Tree {
            grid,
            parent: Vec::with_capacity(capacity),
            cost: Vec::with_capacity(capacity),
            first_child: Vec::with_capacity(capacity),
            next_sibling: Vec::with_capacity(capacity),
            stack: Vec::new(),
        };
        t.parent.push(NONE);
        t.cost.push(0.0);
        t.first_child.push(NONE);
        t.next_sibling.push(NONE);
        t
    }

    fn add(&mut self, p: [f32; 2], parent: u32, cost: f32) -> u32 {
        let i = self.grid.insert(p);
        self.parent.push(parent);
        self.cost.push(cost);
        self.first_child.push(NONE);
        self.next_sibling.push(self.first_child[parent as usize]);
        self.first_child[parent as usize] = i;
        i
    }

    fn reparent(&mut self, v: u32, new_parent: u32, cost: f32) {
        // Unlink v from its old parent's children.
        let old = self.parent[v as usize];
        let mut link = self.first_child[old as usize];
        if link == v {
            self.first_child[old as usize] = self.next_sibling[v as usize];
        } else {
            while link != NONE {
                let next = self.next_sibling[link as usize];
                if next == v {
                    self.next_sibling[link as usize] = self.next_sibling[v as usize];
                    break;
                }
                link = next;
            }
        }
        self.parent[v as usize] = new_parent;
        self.next_sibling[v as usize] = self.first_child[new_parent as usize];
        self.first_child[new_parent as usize] = v;
        self.cost[v as usize] = cost;
        // Recompute the costs of v's subtree.
        self.stack.clear();
        self.stack.push(v);
        while let Some(u) = self.stack.pop() {
            let mut c = self.first_child[u as usize];
            while c != NONE {
                self.cost[c as usize] =
                    self.cost[u as usize] + dist(self.grid.point(u), self.grid.point(c));
                self.stack.push(c);
                c = self.next_sibling[c as usize];
            }
        }
    }

    fn path_to(&self, mut v: u32) -> Vec<[f32; 2]> {
        let mut path = Vec::new();
        while v != NONE {
            path.push(self.grid.point(v));
            v = self.parent[v as usize];
        }
        path.reverse();
        path
    }
}

/// The collision checks of one problem: the published sampled check, and the exact one for tree edges.
struct Checks<'a> {
    obstacles: &'a [Rect],
    resolution: f32,
}

impl Checks<'_> {
    /// The published check, for the line to a random point.
    fn visible(&self, a: [f32; 2], b: [f32; 2]) -> bool {
        maze_segment_free_sampled(a, b, self.obstacles, self.resolution)
    }

    /// A tree edge: the published check and the exact segment test.
    fn free(&self, a: [f32; 2], b: [f32; 2]) -> bool {
        self.visible(a, b) && maze_segment_free(a, b, self.obstacles)
    }
}

/// Plans `problem` with `params` (see the module documentation).
///
/// Errors: [`Error::InvalidArgument`] for a bad problem or `len < 2`
/// ([`MazeProblem::validate`], `length`); [`Error::NoPath`] when no path is found.
pub fn plan_with<R: Rng + ?Sized>(
    params: &RrtParams,
    problem: &MazeProblem,
    len: usize,
    rng: &mut R,
) -> Result<MazePlan> {
    problem.validate()?;
    if len < 2 {
        return Err(Error::invalid("length", format!("must be >= 2, got {len}")));
    }
    let checks = Checks {
        obstacles: problem.obstacles.as_slice(),
        resolution: params.resolution,
    };
    let tree = grow(params, problem, &checks, rng);
    connect_goal(&tree, params, problem.goal, &checks, len)
}

/// The tree after `params.iterations` draws from the published sampling box
/// (start - D/2 .. start + 3D/2 per axis).
fn grow<R: Rng + ?Sized>(
    params: &RrtParams,
    problem: &MazeProblem,
    checks: &Checks<'_>,
    rng: &mut R,
) -> Tree {
    let (start, goal) = (problem.start, problem.goal);
    let span = [goal[0] - start[0], goal[1] - start[1]];
    let lo = [start[0] - span[0] / 2.0, start[1] - span[1] / 2.0];
    let width = [2.0 * span[0], 2.0 * span[1]];
    let cell = params.step.max(params.goal_radius).clamp(0.02, 1.0);
    let mut tree = Tree::new(start, cell, params.iterations + 1);
    let mut near: Vec<(u32, f32)> = Vec::new();
    for _ in 0..params.iterations {
        let q = [
            lo[0] + width[0] * rng.random::<f32>(),
            lo[1] + width[1] * rng.random::<f32>(),
        ];
        extend(&mut tree, &mut near, q, params, checks);
    }
    tree
}

/// One RRT* extension toward `q`: the visible nearest vertex, a step toward
/// `q`, the cheapest parent within the rewiring radius, then the rewiring of
/// the neighbours through the new vertex. `near` is scratch space.
fn extend(
    tree: &mut Tree,
    near: &mut Vec<(u32, f32)>,
    q: [f32; 2],
    params: &RrtParams,
    checks: &Checks<'_>,
) {
    if !maze_point_free(q, checks.obstacles) {
        // No line to a blocked point is free.
        return;
    }
    let Some(nearest) = tree.grid.nearest_where(q, |v| checks.visible(v, q)) else {
        return;
    };
    let from = tree.grid.point(nearest);
    let d = dist(from, q);
    if d == 0.0 {
        return;
    }
    let new = if d <= params.step {
        q
    } else {
        let t = params.step / d;
        [
            from[0] + t * (q[0] - from[0]),
            from[1] + t * (q[1] - from[1]),
        ]
    };
    if !checks.free(from, new) {
        return;
    }
    // Cheapest parent within the rewiring radius.
    near.clear();
    tree.grid
        .within(new, params.rewire_radius, |v, dv| near.push((v, dv)));
    let (mut parent, mut cost) = (nearest, tree.cost[nearest as usize] + dist(from, new));
    for &(v, dv) in near.iter() {
        let c = tree.cost[v as usize] + dv;
        if c < cost && v != nearest && checks.free(tree.grid.point(v), new) {
            (parent, cost) = (v, c);
        }
    }
    let id = tree.add(new, parent, cost);
    // Rewire the neighbours through the new vertex where that is shorter.
    for &(v, dv) in near.iter() {
        if v == parent || dv == 0.0 {
            continue;
        }
        let c = cost + dv;
        if c < tree.cost[v as usize] && checks.free(new, tree.grid.point(v)) {
            tree.reparent(v, id, c);
        }
    }
}

/// Goal connections, cheapest first; the first whose path is exactly free
/// wins (with exactly checked edges that is the first, barring a bug),
/// resampled to `len` states.
fn connect_goal(
    tree: &Tree,
    params: &RrtParams,
    goal: [f32; 2],
    checks: &Checks<'_>,
    len: usize,
) -> Result<MazePlan> {
    let mut joins: Vec<(f32, u32)> = Vec::new();
    tree.grid.within(goal, params.goal_radius, |v, dv| {
        if checks.free(tree.grid.point(v), goal) {
            joins.push((tree.cost[v as usize] + dv, v));
        }
    });
    joins.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    for &(_, v) in &joins {
        let mut path = tree.path_to(v);
        path.push(goal);
        if path
            .windows(2)
            .all(|w| maze_segment_free(w[0], w[1], checks.obstacles))
        {
            let plan = Plan::new(Scenario::Maze, resample(&path, len), 2)?;
            return Ok(MazePlan { plan, path });
        }
    }
    Err(Error::NoPath {
        iterations: params.iterations,
    })
}

#[cfg(test)]
#[path = "rrt_tests.rs"]
mod tests;

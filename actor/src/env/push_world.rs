//! The rapier3d world of one pushing environment: table, box, finger (and the bar), kept apart from the solver's scratch.

use l2e_core::geometry::{
    BAR_CENTER, BAR_HALF_EXTENTS, BOX_BORDER_RADIUS, BOX_FRICTION, BOX_HALF_EXTENTS, BOX_MASS,
    BOX_REST_Z, FINGER_FRICTION, FINGER_RADIUS, SUBSTEP_DT, TABLE_CENTER_Z, TABLE_FRICTION,
    TABLE_HALF_EXTENTS,
};
use rapier3d::prelude::*;

/// Gravity along -z.
const GRAVITY_Z: f32 = -9.81;
/// Half extents of the floor under the table (top at z = 0): not in the
/// reference; it catches a box pushed off the table so that its state stays
/// bounded (it would otherwise fall for the rest of the episode).
const FLOOR_HALF_EXTENTS: [f32; 3] = [10.0, 10.0, 0.05];
/// Friction of the bar: the reference names none; it is a fixture of the table, so it takes the table's.
const BAR_FRICTION: f32 = TABLE_FRICTION;

/// Solver settings. The published environment runs PhysX; rapier here runs
/// one TGS-soft substep (one PGS iteration plus one stabilization iteration)
/// per 0.01 s step, which keeps the box sound (`tests/push_physics.rs`), and
/// leaves at most 1 mm of penetration uncorrected (rapier's default 5 mm would
/// let the resting box sit visibly low).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct SolverSettings {
    /// Rapier's (TGS-soft) substeps per 0.01 s step.
    pub substeps: usize,
    /// Penetration the solver leaves uncorrected, in metres.
    pub allowed_linear_error: f32,
}

pub(crate) const SOLVER: SolverSettings = SolverSettings {
    substeps: 1,
    allowed_linear_error: 0.001,
};

fn integration_parameters(s: SolverSettings) -> IntegrationParameters {
    let mut p = IntegrationParameters {
        dt: SUBSTEP_DT,
        num_solver_iterations: s.substeps,
        normalized_allowed_linear_error: s.allowed_linear_error,
        ..IntegrationParameters::default()
    };
    p.min_ccd_dt = p.dt / 100.0;
    // Contact recycling (rapier's default) keeps a pair's points for up to
    // 0.05 of relative motion and makes contacts depend on when a pair was
    // last fully updated; off, every sub-step recomputes its contacts, which
    // is what makes the shortcut in `push.rs` bitwise exact. It costs about
    // 1.5x in rapier time while the box is awake.
    p.contact_recycling = false;
    p
}

/// Everything rapier keeps between steps (the world state); the
/// [`PhysicsPipeline`] (workspace only) lives beside it in the environment.
pub(crate) struct PushWorld {
    params: IntegrationParameters,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    box_body: RigidBodyHandle,
    finger_body: RigidBodyHandle,
    box_collider: ColliderHandle,
    finger_collider: ColliderHandle,
}

impl PushWorld {
    /// A fresh world: the box at rest at (x, y, 0.65) with identity rotation,
    /// the finger at `finger_abs` (absolute z), the bar when `obstacle`.
    pub fn new(obstacle: bool, box_xy: [f32; 2], finger_abs: [f32; 3]) -> Self {
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();

        let table = ColliderBuilder::cuboid(
            TABLE_HALF_EXTENTS[0],
            TABLE_HALF_EXTENTS[1],
            TABLE_HALF_EXTENTS[2],
        )
        .translation(Vector::new(0.0, 0.0, TABLE_CENTER_Z))
        .friction(TABLE_FRICTION)
        .friction_combine_rule(CoefficientCombineRule::Average);
        colliders.insert(table);

        let floor = ColliderBuilder::cuboid(
            FLOOR_HALF_EXTENTS[0],
            FLOOR_HALF_EXTENTS[1],
            FLOOR_HALF_EXTENTS[2],
        )
        .translation(Vector::new(0.0, 0.0, -FLOOR_HALF_EXTENTS[2]))
        .friction(TABLE_FRICTION)
        .friction_combine_rule(CoefficientCombineRule::Average);
        colliders.insert(floor);

        if obstacle {
            let bar = ColliderBuilder::cuboid(
                BAR_HALF_EXTENTS[0],
                BAR_HALF_EXTENTS[1],
                BAR_HALF_EXTENTS[2],
            )
            .translation(Vector::new(BAR_CENTER[0], BAR_CENTER[1], BAR_CENTER[2]))
            .friction(BAR_FRICTION)
            .friction_combine_rule(CoefficientCombineRule::Average);
            colliders.insert(bar);
        }

        let box_body = bodies.insert(
            RigidBodyBuilder::dynamic().translation(Vector::new(box_xy[0], box_xy[1], BOX_REST_Z)),
        );
        // Round cuboid: the core's half extents minus the border radius, so the
        // full extents stay 0.4 x 0.4 x 0.2.
        let r = BOX_BORDER_RADIUS;
        let box_collider = ColliderBuilder::round_cuboid(
            BOX_HALF_EXTENTS[0] - r,
            BOX_HALF_EXTENTS[1] - r,
            BOX_HALF_EXTENTS[2] - r,
            r,
        )
        .mass(BOX_MASS)
        .friction(BOX_FRICTION)
        .friction_combine_rule(CoefficientCombineRule::Average);
        let box_collider = colliders.insert_with_parent(box_collider, box_body, &mut bodies);

        let finger_body = bodies.insert(
            RigidBodyBuilder::kinematic_position_based().translation(Vector::new(
                finger_abs[0],
                finger_abs[1],
                finger_abs[2],
            )),
        );
        let finger_collider = ColliderBuilder::ball(FINGER_RADIUS)
            .friction(FINGER_FRICTION)
            .friction_combine_rule(CoefficientCombineRule::Average);
        let finger_collider =
            colliders.insert_with_parent(finger_collider, finger_body, &mut bodies);

        PushWorld {
            params: integration_parameters(SOLVER),
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::default(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            box_body,
            finger_body,
            box_collider,
            finger_collider,
        }
    }

    /// Moves the finger to `target` (absolute) over the next physics step and advances 0.01 s.
    pub fn step_to(&mut self, pipeline: &mut PhysicsPipeline, target: [f32; 3]) {
        self.bodies[self.finger_body]
            .set_next_kinematic_translation(Vector::new(target[0], target[1], target[2]));
        pipeline.step(
            Vector::new(0.0, 0.0, GRAVITY_Z),
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    /// Places the finger at `pos` (absolute) without simulating (used when the
    /// physics was skipped because the finger is far from a sleeping box).
    pub fn teleport_finger(&mut self, pos: [f32; 3]) {
        self.bodies[self.finger_body].set_translation(Vector::new(pos[0], pos[1], pos[2]), false);
    }

    /// The finger body's translation (absolute).
    pub fn finger_translation(&self) -> [f32; 3] {
        self.bodies[self.finger_body].translation().to_array()
    }

    /// Box centre (absolute) and orientation (w, x, y, z).
    pub fn box_pose(&self) -> ([f32; 3], [f32; 4]) {
        let b = &self.bodies[self.box_body];
        let t = b.translation();
        let q = b.rotation();
        (t.to_array(), [q.w, q.x, q.y, q.z])
    }

    /// Box linear and angular velocity.
    pub fn box_velocity(&self) -> ([f32; 3], [f32; 3]) {
        let b = &self.bodies[self.box_body];
        (b.linvel().to_array(), b.angvel().to_array())
    }

    /// Whether rapier has put the box to sleep (it is then not integrated and
    /// only a contact can wake it).
    pub fn box_sleeping(&self) -> bool {
        self.bodies[self.box_body].is_sleeping()
    }

    /// Whether the narrow phase tracks a finger-box pair (their broad-phase
    /// boxes overlap), whether or not it has contact points.
    pub fn finger_box_pair(&self) -> bool {
        self.narrow_phase
            .contact_pair(self.finger_collider, self.box_collider)
            .is_some()
    }

    /// A lower bound of the distance from point `p` (absolute) to the box:
    /// the distance to its sharp-edged 0.4 x 0.4 x 0.2 hull in the box frame.
    pub fn box_distance_lower_bound(&self, p: [f32; 3]) -> f32 {
        let pose = self.bodies[self.box_body].position();
        let local = pose.inverse_transform_point(Vector::new(p[0], p[1], p[2]));
        let mut s = 0.0f32;
        for (i, h) in BOX_HALF_EXTENTS.iter().enumerate() {
            let d = (local[i].abs() - h).max(0.0);
            s += d * d;
        }
        s.sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn extents(c: &Collider) -> [f32; 3] {
        let a = c.compute_aabb();
        (a.maxs - a.mins).to_array()
    }

    fn close(a: [f32; 3], b: [f32; 3]) -> bool {
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5)
    }

    #[test]
    fn geometry_matches_the_reference() {
        let w = PushWorld::new(true, [0.5, -0.5], [0.0, 0.0, 0.64]);
        let b = &w.colliders[w.box_collider];
        assert!(close(extents(b), [0.4, 0.4, 0.2]), "box {:?}", extents(b));
        assert_eq!(
            b.shape().as_round_cuboid().map(|r| r.border_radius),
            Some(0.05)
        );
        assert!((w.bodies[w.box_body].mass() - 1.0).abs() < 1e-5);
        assert_eq!(b.friction(), 0.1);
        assert!(close(w.box_pose().0, [0.5, -0.5, 0.65]));
        assert_eq!(w.box_pose().1, [1.0, 0.0, 0.0, 0.0]);
        let f = &w.colliders[w.finger_collider];
        assert_eq!(f.shape().as_ball().map(|s| s.radius), Some(0.06));
        assert_eq!(f.friction(), 0.1);
        assert!(w.bodies[w.finger_body].is_kinematic());
        // Fixed colliders: table, floor, bar.
        let fixed: Vec<&Collider> = w
            .colliders
            .iter()
            .map(|(_, c)| c)
            .filter(|c| c.parent().is_none())
            .collect();
        assert_eq!(fixed.len(), 3);
        let table = fixed[0];
        assert!(close(extents(table), [3.0, 3.0, 0.1]));
        assert!(close(table.translation().to_array(), [0.0, 0.0, 0.5]));
        assert_eq!(table.friction(), 1.0);
        let bar = fixed[2];
        assert!(close(extents(bar), [1.5, 0.1, 0.2]));
        assert!(close(bar.translation().to_array(), [0.0, 0.2, 0.65]));
        for c in [b, f, table, bar] {
            assert_eq!(c.friction_combine_rule(), CoefficientCombineRule::Average);
        }
        assert_eq!(w.params.dt, 0.01);
        assert_eq!(
            PushWorld::new(false, [0.5, -0.5], [0.0, 0.0, 0.64])
                .colliders
                .len(),
            4
        );
    }

    #[test]
    fn distance_bound_is_a_lower_bound() {
        let w = PushWorld::new(false, [0.0, 0.0], [1.0, 1.0, 0.64]);
        assert!((w.box_distance_lower_bound([0.5, 0.0, 0.65]) - 0.3).abs() < 1e-6);
        assert_eq!(w.box_distance_lower_bound([0.1, 0.1, 0.65]), 0.0);
        // Near a rounded corner the true distance is larger than the bound.
        let corner = [0.3, 0.3, 0.65];
        assert!((w.box_distance_lower_bound(corner) - (0.02f32).sqrt()).abs() < 1e-6);
    }
}

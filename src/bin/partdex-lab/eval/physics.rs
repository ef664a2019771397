//! Grasp Displace: how far the object's centre of mass moves when the posed hand, fixed in
//! place, holds it under gravity (docs/RESULTS.md, "What the numbers are").
//!
//! One rapier3d world per measurement, single-threaded and built with `enhanced-determinism`,
//! so the same object and hand give the bit-identical displacement:
//! - the object: a dynamic rigid body, density [`DENSITY_KG_M3`], at rest in its own frame. Its
//!   collider is its eval voxel solid ([`super::mesh::VoxelSolid`], 3 mm voxels, the solid of
//!   the penetration volume) cut into boxes of whole voxels ([`VoxelSolid::boxes`]), one cuboid
//!   each: a convex decomposition that is exactly the solid, so a mug stays hollow and its
//!   handle keeps its hole;
//! - the hand: a fixed body with the closed posed hand mesh ([`super::mesh::ClosedMesh`], the
//!   mesh of the penetration measures) as a triangle-mesh collider;
//! - gravity [`GRAVITY_M_S2`] along −z (the objects rest on z = 0 in their frame), no ground:
//!   the hand alone has to hold the object;
//! - [`STEPS`] steps of [`STEP_S`] (0.15 s), friction [`FRICTION`], restitution
//!   [`RESTITUTION`], rapier's length unit [`LENGTH_UNIT_M`]; everything else rapier's default
//!   (4 solver substeps per step).
//!
//! An object the hand does not hold falls freely: [`free_fall_m`] (11.1 cm at these settings)
//! bounds the metric; it is reported as it is, not clamped. docs/DECISIONS.md, "Grasp
//! Displace", has the decompositions that were measured and not chosen.

use parry3d::math::{Pose, Vector};
use parry3d::shape::SharedShape;
use rapier3d::prelude::{ColliderBuilder, IntegrationParameters, PhysicsWorld, RigidBodyBuilder};

use super::mesh::VoxelSolid;

/// Simulated time step (s).
pub const STEP_S: f32 = 1.0 / 240.0;
/// Steps simulated: 36 × 1/240 s = 0.15 s.
pub const STEPS: usize = 36;
/// Gravity (m/s²), along −z.
pub const GRAVITY_M_S2: f32 = 9.81;
/// Density of every object (kg/m³). Only the distribution of mass matters here (the hand is
/// fixed, so every force on the object scales with its mass); 500 kg/m³ is a plastic or wooden
/// object's order of magnitude.
pub const DENSITY_KG_M3: f32 = 500.0;
/// Friction coefficient of the object and of the hand (combined as their mean): high, as for a
/// soft skin on a hard object.
pub const FRICTION: f32 = 3.0;
/// Restitution of the object and the hand: no bounce.
pub const RESTITUTION: f32 = 0.0;
/// rapier's length unit (m): the objects' scale, which sets its contact tolerances (allowed
/// penetration 0.5 mm, prediction distance 2 mm, corrective velocity ≤ 0.3 m/s).
pub const LENGTH_UNIT_M: f32 = 0.1;

/// An object's collider: a shape placed in the object's frame.
#[derive(Clone)]
pub struct ObjectShape {
    shape: SharedShape,
    at: Pose,
    parts: usize,
}

impl ObjectShape {
    /// The voxels of `solid` merged into boxes ([`VoxelSolid::boxes`]), one cuboid each, as one
    /// compound collider: exactly the solid. `None` when the solid is empty.
    pub fn boxes(solid: &VoxelSolid) -> Option<Self> {
        let parts: Vec<(Pose, SharedShape)> = solid
            .boxes()
            .into_iter()
            .map(|(lo, hi)| {
                let (lo, hi) = (Vector::from_array(lo), Vector::from_array(hi));
                let half = (hi - lo) / 2.0;
                (Pose::from_translation(lo + half), SharedShape::cuboid(half.x, half.y, half.z))
            })
            .collect();
        let n = parts.len();
        (n > 0).then(|| Self { shape: SharedShape::compound(parts), at: Pose::IDENTITY, parts: n })
    }

    /// Any parry3d shape placed at `at` in the object's frame, as one part.
    #[cfg(test)]
    pub fn new(shape: SharedShape, at: Pose) -> Self {
        Self { shape, at, parts: 1 }
    }

    /// How many convex parts the collider has.
    pub fn parts(&self) -> usize {
        self.parts
    }
}

/// A fixed collider of the hand's body: a shape placed in the object's frame.
pub type Fixed = (Pose, SharedShape);

/// Simulate the object under gravity against the fixed colliders `hand` for [`STEPS`] steps;
/// returns the displacement of its centre of mass (m). Fails only when the simulation loses the
/// body or its state stops being finite.
pub fn displacement(object: &ObjectShape, hand: &[Fixed]) -> Result<f32, String> {
    let mut world =
        PhysicsWorld { gravity: Vector::new(0.0, 0.0, -GRAVITY_M_S2), ..PhysicsWorld::default() };
    world.integration_parameters.dt = STEP_S;
    world.integration_parameters.length_unit = LENGTH_UNIT_M;
    let collider = ColliderBuilder::new(object.shape.clone())
        .position(object.at)
        .density(DENSITY_KG_M3)
        .friction(FRICTION)
        .restitution(RESTITUTION);
    let (body, _) = world.insert(RigidBodyBuilder::dynamic().can_sleep(false), collider);
    if !hand.is_empty() {
        let fixed = world.insert_body(RigidBodyBuilder::fixed());
        for (at, shape) in hand {
            let c = ColliderBuilder::new(shape.clone())
                .position(*at)
                .friction(FRICTION)
                .restitution(RESTITUTION);
            world.colliders.insert_with_parent(c, fixed, &mut world.bodies);
        }
    }
    let com = |w: &PhysicsWorld| w.bodies.get(body).map(|b| b.center_of_mass());
    let start = com(&world).ok_or("the object's body is missing")?;
    for _ in 0..STEPS {
        world.step();
    }
    let end = com(&world).ok_or("the object's body is missing")?;
    let d = (end - start).length();
    if !d.is_finite() {
        return Err(format!("displacement {d}: the simulation diverged"));
    }
    Ok(d)
}

/// The displacement (m) of a body falling freely from rest for [`STEPS`] steps under rapier's
/// integrator (the bound of Grasp Displace): per step `k` substeps (rapier's default solver
/// iterations, 4) of semi-implicit Euler with `h = STEP_S / k`, velocity first, so after
/// `m = STEPS · k` substeps `g h² m (m + 1) / 2` (11.1 cm; ½ g t² = 11.0 cm).
pub fn free_fall_m() -> f64 {
    let substeps = IntegrationParameters::default().num_solver_iterations;
    let h = STEP_S as f64 / substeps as f64;
    let m = (STEPS * substeps) as f64;
    GRAVITY_M_S2 as f64 * h * h * m * (m + 1.0) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4 cm cube with its lower face on z = 0.
    fn cube() -> ObjectShape {
        let at = Pose::from_translation(Vector::new(0.0, 0.0, 0.02));
        ObjectShape::new(SharedShape::cuboid(0.02, 0.02, 0.02), at)
    }

    #[test]
    fn the_boxes_of_a_sampled_cube_are_the_cube() {
        // the eval's path: the voxel solid of the surface samples (1 mm) of a 4 cm cube
        let mut pts = Vec::new();
        for i in 0..41 * 41 * 41 {
            let c = [i % 41, (i / 41) % 41, i / 1681];
            if c.iter().any(|x| *x == 0 || *x == 40) {
                pts.push(c.map(|x| 0.001 * x as f32));
            }
        }
        let solid = VoxelSolid::new(&pts, 0.002);
        let shape = ObjectShape::boxes(&solid).unwrap();
        // the cells holding a sample span 0–4.2 cm (a voxel beyond the samples on the upper
        // side): one box, its mass that of the solid, its centre the cube's
        assert_eq!(shape.parts(), 1);
        let mp = shape.shape.mass_properties(DENSITY_KG_M3);
        let volume = solid.volume_where([-1.0; 3], [1.0; 3], |_| true) as f32;
        assert!((volume - 0.042f32.powi(3)).abs() < 1e-3 * volume, "{volume}");
        assert!((mp.mass() - DENSITY_KG_M3 * volume).abs() < 1e-3 * mp.mass(), "{}", mp.mass());
        let com = shape.at.transform_point(mp.local_com);
        assert!((com - Vector::splat(0.021)).length() < 1e-4, "{com:?}");
    }

    /// A closed box shell of six cuboid walls (2 mm thick) around the 4 cm cube, 1 mm gap.
    fn shell() -> Vec<Fixed> {
        let (h, t) = (0.021f32, 0.001f32);
        let c = Vector::new(0.0, 0.0, 0.02);
        let mut walls = Vec::new();
        for k in 0..3 {
            for s in [-1.0f32, 1.0] {
                let mut half = Vector::splat(h + 2.0 * t);
                half[k] = t;
                let mut off = Vector::ZERO;
                off[k] = s * (h + t);
                walls.push((
                    Pose::from_translation(c + off),
                    SharedShape::cuboid(half.x, half.y, half.z),
                ));
            }
        }
        walls
    }

    #[test]
    fn without_a_hand_the_object_falls_as_the_integrator_says() {
        let d = displacement(&cube(), &[]).unwrap() as f64;
        let expected = free_fall_m();
        assert!((d - expected).abs() < 1e-4 * expected, "{d} vs {expected}");
        // close to ½ g t² (0.110 m for 0.15 s)
        let t = STEPS as f64 * STEP_S as f64;
        let half_g_t2 = 0.5 * GRAVITY_M_S2 as f64 * t * t;
        assert!((d - half_g_t2).abs() < 0.01 * half_g_t2, "{d} vs {half_g_t2}");
    }

    #[test]
    fn a_closed_shell_holds_the_object() {
        let d = displacement(&cube(), &shell()).unwrap();
        assert!(d < 0.003, "{d}");
    }

    #[test]
    fn a_cup_without_a_bottom_lets_it_fall_and_one_with_a_bottom_holds_it() {
        // the shell's four side walls only: no friction grip (1 mm gap), the cube falls through
        let sides: Vec<Fixed> = shell().into_iter().take(4).collect();
        let d = displacement(&cube(), &sides).unwrap() as f64;
        assert!(d > 0.9 * free_fall_m(), "{d}");
        // and with the bottom wall: a cup
        let cup: Vec<Fixed> = shell().into_iter().take(5).collect();
        let d = displacement(&cube(), &cup).unwrap();
        assert!(d < 0.003, "{d}");
    }

    #[test]
    fn the_same_inputs_give_the_same_displacement_bit_for_bit() {
        // a steep ramp (80°, steeper than the friction holds) touching the cube's lower edge:
        // the cube slides and tumbles along it, many contacts
        let ramp =
            Pose::new(Vector::new(0.0, 0.02, -0.01), Vector::new(80f32.to_radians(), 0.0, 0.0));
        let hand: Vec<Fixed> = vec![(ramp, SharedShape::cuboid(0.05, 0.05, 0.002))];
        let a = displacement(&cube(), &hand).unwrap();
        let b = displacement(&cube(), &hand).unwrap();
        let free = free_fall_m();
        assert!(a > 0.002 && (a as f64) < 0.99 * free, "{a}");
        assert_eq!(a.to_bits(), b.to_bits());
    }
}

//! The loose parts in the world: their bodies, the start-overlap check, and what the plant
//! reports of them after a step.

use super::*;
use crate::part::{Part as LoosePart, PartState, START_OVERLAP};

/// Group of the loose parts: they collide with everything, the fingers included.
const G_PART: Group = Group::GROUP_12;
/// Friction the fingers and the table take when parts are present, so that a part's own
/// coefficient is the one that acts (rapier combines a pair with the smaller one).
const PAD_FRICTION: f32 = 1.0;
/// The fingers' motor damping (N s/m) while parts are present. A finger stopped by a part
/// squeezes with D * v*: 500 N s/m at the 0.024 m/s a finger runs at reaches the 10 N cap
/// (the URDF's effort) once 0.24 mm short of the target, as a hobby servo pushes its stall
/// torque against a stop. The gripper model's own 3 N s/m squeezes with 0.07 N, too little
/// to lift anything; it stays when there are no parts, because the stiffer fingers react on
/// the wrist and move the shipped figures (the orientation circle's max from 2.69 to 3.07 mm).
pub(super) const GRIP_DAMPING: f64 = 500.0;
/// Natural frequency of contacts (Hz) while parts are present.
const GRIP_CONTACT_HZ: f32 = 300.0;
/// A finger within this of a part (m) touches it.
const TOUCH: f32 = 5e-4;

/// One loose part's handles.
#[derive(Clone, Debug)]
pub(super) struct Loose {
    name: String,
    body: RigidBodyHandle,
    collider: ColliderHandle,
}

/// Puts every part in the world as a dynamic body, names its collider, and adds it to the
/// environment that clearances measure; fails on a bad value or a part that starts inside
/// anything else.
pub(super) fn insert(
    world: &mut PhysicsWorld,
    parts: &[LoosePart],
    names: &mut HashMap<ColliderHandle, String>,
    env_parts: &mut Vec<(Part, bool)>,
) -> Result<Vec<Loose>, PlantError> {
    let mut loose = Vec::new();
    for (i, p) in parts.iter().enumerate() {
        p.check(i)?;
        if names.values().any(|n| *n == p.name) {
            return Err(PlantError::DuplicateName {
                name: p.name.clone(),
            });
        }
        let pose = super::upright(&p.shape.shape(), &p.pose);
        let body = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(to_rapier_pose(&pose))
                // A carried part moves a few mm a step: no tunnelling through a finger.
                .ccd_enabled(true),
        );
        let collider = world.colliders.insert_with_parent(
            super::collider_of(&p.shape.shape())
                .mass(p.mass as f32)
                .friction(p.friction as f32)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .collision_groups(groups(G_PART, Group::ALL)),
            body,
            &mut world.bodies,
        );
        names.insert(collider, p.name.clone());
        env_parts.push((
            Part {
                name: p.name.clone(),
                handle: collider,
                body: Some(body),
            },
            false,
        ));
        loose.push(Loose {
            name: p.name.clone(),
            body,
            collider,
        });
    }
    if !loose.is_empty() {
        // rapier's contacts are springs tuned for stacks (30 Hz); a 50 g part squeezed at
        // 10 N would let the fingers sink 6 mm into it. 300 Hz holds it to well under 0.1 mm.
        world
            .integration_parameters
            .contact_softness
            .natural_frequency = GRIP_CONTACT_HZ;
        world
            .integration_parameters
            .static_contact_softness
            .natural_frequency = GRIP_CONTACT_HZ;
        for (handle, name) in names.iter() {
            if [FINGERS.0, FINGERS.1, TABLE].contains(&name.as_str())
                && let Some(co) = world.colliders.get_mut(*handle)
            {
                co.set_friction(PAD_FRICTION);
            }
        }
    }
    check_start_overlaps(world, &loose, names)?;
    Ok(loose)
}

/// Fails if a part starts overlapping any other collider by more than [`START_OVERLAP`].
fn check_start_overlaps(
    world: &PhysicsWorld,
    loose: &[Loose],
    names: &HashMap<ColliderHandle, String>,
) -> Result<(), PlantError> {
    for l in loose {
        let Some(co) = world.colliders.get(l.collider) else {
            continue;
        };
        let mut others: Vec<(&ColliderHandle, &String)> =
            names.iter().filter(|(h, _)| **h != l.collider).collect();
        // The first overlap by name, so the error does not depend on hashing.
        others.sort_by(|a, b| a.1.cmp(b.1));
        for (h, other) in others {
            let Some(oc) = world.colliders.get(*h) else {
                continue;
            };
            let depth =
                match query::contact(co.position(), co.shape(), oc.position(), oc.shape(), 0.0) {
                    Ok(Some(c)) => -f64::from(c.dist),
                    _ => 0.0,
                };
            if depth > START_OVERLAP {
                return Err(PlantError::PartOverlaps {
                    part: l.name.clone(),
                    other: other.clone(),
                    depth,
                    limit: START_OVERLAP,
                });
            }
        }
    }
    Ok(())
}

impl Plant {
    /// Every loose part's pose and whether both fingers touch it, after the last step, in
    /// the order of the configuration.
    pub fn parts(&self) -> Vec<PartState> {
        self.loose
            .iter()
            .filter_map(|l| {
                let rb = self.world.bodies.get(l.body)?;
                let touching = |finger: &str| {
                    self.robot_parts
                        .iter()
                        .filter(|p| p.name == finger)
                        .any(|p| self.touch(p.handle, l.collider))
                };
                Some(PartState {
                    name: l.name.clone(),
                    pose: to_f64_pose(rb.position()),
                    held: touching(FINGERS.0) && touching(FINGERS.1),
                })
            })
            .collect()
    }

    /// Whether the last narrow phase has the two colliders within [`TOUCH`].
    fn touch(&self, a: ColliderHandle, b: ColliderHandle) -> bool {
        self.world
            .narrow_phase
            .contact_pair(a, b)
            .is_some_and(|cp| {
                cp.manifolds()
                    .iter()
                    .flat_map(|m| m.points.iter())
                    .any(|pt| pt.dist <= TOUCH)
            })
    }
}

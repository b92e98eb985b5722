//! The loose parts judged from what the plant reported each period: picked up, never
//! dropped, ending upright within the tolerances of their place targets, and touching
//! nothing but the fingers and the table. The references are the scenario's place targets;
//! angles are measured here from the poses' rotations.

use std::collections::BTreeMap;

use lynx_plant::{PartShape, Pose};

use super::Verdict;
use super::reference::{angle_between, distance};
use crate::lockstep::RunLog;
use crate::record::Sample;
use crate::scenario::parts::{PartContact, classify};
use crate::scenario::{PartEntry, Scenario};

/// Fingers closed this much narrower than a part's grip width (m) no longer hold it between
/// them: the part slipped out.
const SLIPPED_OUT: f64 = 2e-3;

/// What became of the parts.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub(super) struct PartsOutcome {
    /// A part slipped out of the fingers before they opened.
    pub dropped: bool,
    /// A part let go ended tipped over or below its target.
    pub fell: bool,
}

/// Judges every part with a place target; records misses, notes and figures.
pub(super) fn judge(
    s: &Scenario,
    log: &RunLog,
    v: &mut Verdict,
    notes: &mut Vec<String>,
    metrics: &mut BTreeMap<String, f64>,
) -> PartsOutcome {
    let mut out = PartsOutcome::default();
    for (pair, n) in &log.part_contacts {
        match classify(&s.environment, &pair.a, &pair.b) {
            PartContact::Astray => v.check(false, || {
                format!("a part touched what it should not: {pair} in {n} steps")
            }),
            _ => notes.push(format!("handling: {pair} in {n} steps")),
        }
    }
    for (i, entry) in s.environment.parts.iter().enumerate() {
        let Some(target) = &entry.place else { continue };
        let track: Vec<(&Sample, &lynx_plant::PartState)> = log
            .samples
            .iter()
            .filter_map(|x| x.parts.get(i).map(|p| (x, p)))
            .collect();
        let Some(first_held) = track.iter().position(|(_, p)| p.held) else {
            v.check(false, || {
                format!("part `{}` was never held by both fingers", entry.name)
            });
            continue;
        };
        if let Some(t) = slipped_out(entry, &track[first_held..]) {
            out.dropped = true;
            v.check(false, || {
                format!(
                    "part `{}` slipped out of the fingers at t = {t:.2} s",
                    entry.name
                )
            });
            continue;
        }
        let Some((_, last)) = track.last() else {
            continue;
        };
        let goal = target.pose();
        let distance = distance(&last.pose.translation, &goal.translation);
        let tilt = tilt(&last.pose);
        // A cylinder's turn about its own axis is not seen.
        let angle = match entry.shape {
            PartShape::Cylinder { .. } => tilt,
            PartShape::Box { .. } => angle_between(&last.pose.rotation, &goal.rotation),
        };
        metrics.insert(format!("part_{}_place_error_m", entry.name), distance);
        metrics.insert(format!("part_{}_place_angle_rad", entry.name), angle);
        metrics.insert(format!("part_{}_tilt_rad", entry.name), tilt);
        let tol = &s.tolerances;
        let below = goal.translation[2] - last.pose.translation[2];
        if tilt > tol.place_orientation || below > tol.place_position {
            out.fell = true;
            v.check(false, || {
                format!(
                    "part `{}` fell: it ends tipped {:.2} rad and {:.1} mm below its place target",
                    entry.name,
                    tilt,
                    below * 1e3
                )
            });
            continue;
        }
        v.check(distance <= tol.place_position, || {
            format!(
                "part `{}` ends {:.1} mm from its place target, over the {:.1} mm tolerance",
                entry.name,
                distance * 1e3,
                tol.place_position * 1e3
            )
        });
        v.check(angle <= tol.place_orientation, || {
            format!(
                "part `{}` ends turned {:.3} rad from its place target, over the {:.3} rad tolerance",
                entry.name, angle, tol.place_orientation
            )
        });
    }
    out
}

/// When a part once held was first neither held nor between the fingers: not held while the
/// fingers closed narrower than the part.
fn slipped_out(entry: &PartEntry, track: &[(&Sample, &lynx_plant::PartState)]) -> Option<f64> {
    let narrowest = entry.grip_width() - SLIPPED_OUT;
    track
        .iter()
        .find(|(x, p)| !p.held && x.gripper_opening < narrowest)
        .map(|(x, _)| x.t)
}

/// The angle between a part's own vertical and the world's (rad).
fn tilt(p: &Pose) -> f64 {
    p.rotation[2][2].clamp(-1.0, 1.0).acos()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn turned_about_x(angle: f64) -> Pose {
        let (s, c) = angle.sin_cos();
        Pose {
            rotation: [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
            translation: [0.0; 3],
        }
    }

    #[test]
    fn angles_of_a_part_tipped_about_a_horizontal_axis() {
        let tipped = turned_about_x(0.3);
        assert!((tilt(&tipped) - 0.3).abs() < 1e-12);
        assert!(
            (angle_between(&tipped.rotation, &turned_about_x(0.0).rotation) - 0.3).abs() < 1e-12
        );
        assert!(
            (angle_between(&tipped.rotation, &turned_about_x(-0.2).rotation) - 0.5).abs() < 1e-12
        );
    }
}

//! A validated request run through the firmware's kinematics (in `f64`), and the results
//! as they are printed.

use super::*;

/// One request, validated.
#[derive(Debug, Clone, PartialEq)]
pub enum Request {
    /// Forward kinematics at `q`.
    Fk {
        /// Joint angles (rad).
        q: [f64; JOINTS],
    },
    /// The Jacobian at `q`, and J qdot when `qdot` is given.
    Jacobian {
        /// Joint angles (rad).
        q: [f64; JOINTS],
        /// Joint rates (rad/s).
        qdot: Option<[f64; JOINTS]>,
    },
    /// Every IK branch of a pose (row-major 4x4, m).
    Ik {
        /// The pose.
        pose: [[f64; 4]; 4],
    },
    /// Joint rates for the twist `xi` at `q`.
    Ivk {
        /// Joint angles (rad).
        q: [f64; JOINTS],
        /// Tool twist (m/s, rad/s).
        xi: [f64; 6],
        /// Damping.
        damping: DampingChoice,
    },
}

/// A point of the chain, for JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct JointOriginsOut {
    /// Frame 0 origin (m).
    pub base: [f64; 3],
    /// Shoulder axis (m).
    pub shoulder: [f64; 3],
    /// Elbow axis (m).
    pub elbow: [f64; 3],
    /// Wrist centre (m).
    pub wrist: [f64; 3],
    /// Tool point (m).
    pub tool: [f64; 3],
}

/// The answer of `kin fk`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FkOut {
    /// Joint angles (rad).
    pub q: [f64; JOINTS],
    /// Tool pose, 4x4 row-major (m).
    pub pose: [[f64; 4]; 4],
    /// The chain's origins in frame 0 (m).
    pub joint_origins: JointOriginsOut,
}

/// The answer of `kin jacobian`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct JacobianOut {
    /// Joint angles (rad).
    pub q: [f64; JOINTS],
    /// Joint rates (rad/s), when given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qdot: Option<[f64; JOINTS]>,
    /// J qdot (m/s, rad/s), when rates were given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub xi: Option<[f64; 6]>,
    /// 6 rows (v then omega) of 5.
    pub jacobian: [[f64; JOINTS]; 6],
    /// Largest first.
    pub singular_values: [f64; JOINTS],
    /// Singular values above the rank tolerance.
    pub rank: usize,
    /// Product of the singular values.
    pub manipulability: f64,
    /// `none`, `elbow`, `wrist_over_base` or `both`.
    pub singularity: &'static str,
}

/// A limit violation, for JSON.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViolationOut {
    /// Joint number, 1-based (q1..q5).
    pub joint: usize,
    /// The joint's value (rad).
    pub value: f64,
    /// The limit it passes (rad).
    pub limit: f64,
    /// Readable form.
    pub message: String,
}

/// One IK branch, for JSON.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BranchOut {
    /// Joint angles (rad).
    pub q: [f64; JOINTS],
    /// `front` or `back`.
    pub base: &'static str,
    /// `up` or `down`.
    pub elbow: &'static str,
    /// Every joint within its limits.
    pub within_limits: bool,
    /// The first joint outside its limits.
    pub violation: Option<ViolationOut>,
}

/// The answer of `kin ik`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IkOut {
    /// The requested pose, 4x4 row-major (m).
    pub pose: [[f64; 4]; 4],
    /// Every branch, base front before back, elbow up before down.
    pub branches: Vec<BranchOut>,
}

/// The answer of `kin ivk`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IvkOut {
    /// Joint angles (rad).
    pub q: [f64; JOINTS],
    /// The requested twist (m/s, rad/s).
    pub xi: [f64; 6],
    /// Joint rates (rad/s).
    pub qdot: [f64; JOINTS],
    /// xi - J qdot.
    pub residual: [f64; 6],
    /// |residual| / |xi|.
    pub relative_residual: f64,
    /// Smallest singular value of J.
    pub sigma_min: f64,
    /// The damping lambda applied.
    pub damping: f64,
    /// `exact`, `degraded` or `infeasible`.
    pub quality: &'static str,
}

/// The answer to one request.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Output {
    /// Of `fk`.
    Fk(FkOut),
    /// Of `jacobian`.
    Jacobian(JacobianOut),
    /// Of `ik`.
    Ik(IkOut),
    /// Of `ivk`.
    Ivk(IvkOut),
}

fn v3(v: &Vector3<f64>) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

/// Forward kinematics: tool pose and joint origins.
pub fn forward_kinematics(q: &[f64; JOINTS]) -> FkOut {
    let robot = Robot::<f64>::lynx();
    let qv = Joints::from_row_slice(q);
    let o = fk::joint_origins(&robot, &qv);
    FkOut {
        q: *q,
        pose: fk::tool_pose(&robot, &qv).to_homogeneous(),
        joint_origins: JointOriginsOut {
            base: v3(&o.base),
            shoulder: v3(&o.shoulder),
            elbow: v3(&o.elbow),
            wrist: v3(&o.wrist),
            tool: v3(&o.tool),
        },
    }
}

/// The Jacobian and its singularity analysis, and J qdot for given rates.
pub fn jacobian_report(q: &[f64; JOINTS], qdot: Option<&[f64; JOINTS]>) -> JacobianOut {
    let robot = Robot::<f64>::lynx();
    let qv = Joints::from_row_slice(q);
    let j = jacobian::jacobian(&robot, &qv);
    let a = singularity::analyse(&robot, &qv, &Tolerances::default());
    let xi = qdot.map(|qd| {
        let x = twist::forward(&j, &Joints::from_row_slice(qd));
        std::array::from_fn(|i| x[i])
    });
    JacobianOut {
        q: *q,
        qdot: qdot.copied(),
        xi,
        jacobian: std::array::from_fn(|r| std::array::from_fn(|c| j[(r, c)])),
        singular_values: a.singular_values,
        rank: a.rank,
        manipulability: a.manipulability,
        singularity: a.kind.name(),
    }
}

/// Every IK branch of a row-major 4x4 pose.
pub fn inverse_kinematics(pose: &[[f64; 4]; 4]) -> Result<IkOut, LineError> {
    let robot = Robot::<f64>::lynx();
    let p = pose_from_rows("pose", pose)?;
    let sol = ik::solve(&robot, &p, &IkConfig::default()).map_err(KinError::Ik)?;
    let branches = sol
        .branches
        .iter()
        .map(|b| BranchOut {
            q: std::array::from_fn(|i| b.q[i]),
            base: match b.base {
                Base::Front => "front",
                Base::Back => "back",
            },
            elbow: match b.elbow {
                Elbow::Up => "up",
                Elbow::Down => "down",
            },
            within_limits: b.within_limits(),
            violation: b.violation.map(|v| ViolationOut {
                joint: v.joint + 1,
                value: f64::from(v.value),
                limit: f64::from(v.limit),
                message: v.to_string(),
            }),
        })
        .collect();
    Ok(IkOut {
        pose: *pose,
        branches,
    })
}

/// Joint rates for a twist at `q`.
pub fn inverse_velocity(
    q: &[f64; JOINTS],
    xi: &[f64; 6],
    damping: DampingChoice,
) -> Result<IvkOut, KinError> {
    let robot = Robot::<f64>::lynx();
    let j = jacobian::jacobian(&robot, &Joints::from_row_slice(q));
    let config = SolverConfig {
        // A cold start per request: enough inverse-iteration steps for a converged sigma_min
        // (the firmware's 2 assume a workspace warm from the previous period).
        iterations: 30,
        ..damping.config()
    };
    let s = twist::solve(
        &j,
        &Twist::from_row_slice(xi),
        &config,
        &mut Workspace::new(),
    )
    .map_err(KinError::Solve)?;
    Ok(IvkOut {
        q: *q,
        xi: *xi,
        qdot: std::array::from_fn(|i| s.qdot[i]),
        residual: std::array::from_fn(|i| s.residual[i]),
        relative_residual: s.relative_residual,
        sigma_min: s.sigma_min,
        damping: s.damping,
        quality: match s.quality {
            Quality::Exact => "exact",
            Quality::Degraded => "degraded",
            Quality::Infeasible => "infeasible",
        },
    })
}

/// Answers one request.
pub fn evaluate(request: &Request) -> Result<Output, LineError> {
    Ok(match request {
        Request::Fk { q } => Output::Fk(forward_kinematics(q)),
        Request::Jacobian { q, qdot } => Output::Jacobian(jacobian_report(q, qdot.as_ref())),
        Request::Ik { pose } => Output::Ik(inverse_kinematics(pose)?),
        Request::Ivk { q, xi, damping } => Output::Ivk(inverse_velocity(q, xi, *damping)?),
    })
}

//! [`Arm`]: any serial arm described by a [`ChainSpec`] as a [`Plant`], with the joint friction
//! and effort limits of its model and an optional payload switched on mid-run.

use nalgebra::{SMatrix, SVector, Vector3};

use crate::error::{Error, Result};
use crate::plant::{rk4_stages, Plant, State};
use crate::rbd::{ChainSpec, Inertia, Model};

/// A load rigidly fixed to the tip frame from time `t_on` on, unknown to the controllers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Payload {
    /// Mass properties in the tip frame ([`ChainSpec::tip`]); [`Inertia::point`] for a point mass.
    pub inertia: Inertia,
    /// When it is picked up (s); `f64::NEG_INFINITY` (or any t ≤ 0) for from the start.
    pub t_on: f64,
}

/// How an [`Arm`] is built beyond what its model file says.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmOptions {
    /// Gravity in base coordinates (m/s²).
    pub gravity: Vector3<f64>,
    pub payload: Option<Payload>,
    /// Velocity scale `ω_c` of the smoothed Coulomb friction `Fc·tanh(θ̇/ω_c)` (rad/s), as the
    /// joint-1 plant smooths it.
    pub coulomb_velocity: f64,
}

impl Default for ArmOptions {
    fn default() -> Self {
        Self {
            gravity: Vector3::new(0.0, 0.0, -9.81),
            payload: None,
            coulomb_velocity: 0.01,
        }
    }
}

/// A serial arm with `N` joints: `M(θ)θ̈ + C θ̇ + g(θ) + b θ̇ + Fc·tanh(θ̇/ω_c) + τ_d = sat(τ)`,
/// where `sat` clamps each joint to its effort limit.
///
/// The rigid-body methods (`mass_matrix` … `forward_dynamics`) are the arm as its model
/// describes it, without friction and without the payload, as Pinocchio computes them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arm<const N: usize> {
    model: Model<N>,
    /// The model with the payload added, and when it is switched on.
    loaded: Option<(Model<N>, f64)>,
    damping: SVector<f64, N>,
    friction: SVector<f64, N>,
    tau_max: SVector<f64, N>,
    coulomb_velocity: f64,
}

fn model_err(joint: usize, name: &'static str, value: f64, rule: &'static str) -> Error {
    Error::InvalidModel { joint, name, value, rule }
}

impl<const N: usize> Arm<N> {
    /// Builds the arm. Errors name the joint (from 0), the parameter and the rule; a spec with
    /// a joint count other than `N` is refused.
    pub fn new(spec: &ChainSpec, options: ArmOptions) -> Result<Self> {
        let model = Model::new(spec, options.gravity)?;
        let mut damping = SVector::zeros();
        let mut friction = SVector::zeros();
        let mut tau_max = SVector::zeros();
        for (i, j) in spec.joints.iter().enumerate() {
            if !(j.damping.is_finite() && j.damping >= 0.0) {
                return Err(model_err(i, "damping", j.damping, "must be finite and ≥ 0"));
            }
            if !(j.friction.is_finite() && j.friction >= 0.0) {
                return Err(model_err(i, "friction", j.friction, "must be finite and ≥ 0"));
            }
            if j.effort.is_nan() || j.effort <= 0.0 {
                return Err(model_err(i, "effort", j.effort, "must be > 0 (infinite for no limit)"));
            }
            if j.lower.is_nan() || j.upper.is_nan() || j.lower > j.upper {
                return Err(model_err(i, "lower", j.lower, "position limits must satisfy lower ≤ upper"));
            }
            if j.velocity.is_nan() || j.velocity <= 0.0 {
                return Err(model_err(i, "velocity", j.velocity, "must be > 0 (infinite for no limit)"));
            }
            damping[i] = j.damping;
            friction[i] = j.friction;
            tau_max[i] = j.effort;
        }
        let w = options.coulomb_velocity;
        if !(w.is_finite() && w > 0.0) {
            return Err(Error::InvalidParameter {
                name: "coulomb_velocity",
                joint: crate::error::Joint(None),
                value: w,
                rule: "must be finite and > 0",
            });
        }
        let loaded = match options.payload {
            None => None,
            Some(p) => {
                super::rbd::model::check_inertia(N - 1, &p.inertia).map_err(|e| match e {
                    Error::InvalidModel { name, value, rule, .. } => Error::InvalidParameter {
                        name: payload_name(name),
                        joint: crate::error::Joint(None),
                        value,
                        rule,
                    },
                    other => other,
                })?;
                if p.t_on.is_nan() || p.t_on == f64::INFINITY {
                    return Err(Error::InvalidParameter {
                        name: "payload.t_on",
                        joint: crate::error::Joint(None),
                        value: p.t_on,
                        rule: "must be a time (−∞ for from the start)",
                    });
                }
                Some((model.with_payload(&p.inertia), p.t_on))
            }
        };
        Ok(Self {
            model,
            loaded,
            damping,
            friction,
            tau_max,
            coulomb_velocity: w,
        })
    }

    /// The rigid-body model (no payload).
    pub fn model(&self) -> &Model<N> {
        &self.model
    }

    /// The model in force at time `t`: with the payload once it is on.
    #[inline]
    pub fn model_at(&self, t: f64) -> &Model<N> {
        match &self.loaded {
            Some((m, t_on)) if t >= *t_on => m,
            _ => &self.model,
        }
    }

    /// Effort limits (N·m or N); infinite where the model gives none.
    pub fn tau_max(&self) -> SVector<f64, N> {
        self.tau_max
    }

    /// Viscous friction per joint.
    pub fn damping(&self) -> SVector<f64, N> {
        self.damping
    }

    /// Coulomb friction level per joint.
    pub fn friction(&self) -> SVector<f64, N> {
        self.friction
    }

    pub fn mass_matrix(&self, theta: &SVector<f64, N>) -> SMatrix<f64, N, N> {
        self.model.mass_matrix(theta)
    }

    pub fn nonlinear_effects(&self, theta: &SVector<f64, N>, theta_dot: &SVector<f64, N>) -> SVector<f64, N> {
        self.model.nonlinear_effects(theta, theta_dot)
    }

    pub fn gravity_torque(&self, theta: &SVector<f64, N>) -> SVector<f64, N> {
        self.model.gravity_torque(theta)
    }

    pub fn inverse_dynamics(&self, theta: &SVector<f64, N>, theta_dot: &SVector<f64, N>, theta_ddot: &SVector<f64, N>) -> SVector<f64, N> {
        self.model.inverse_dynamics(theta, theta_dot, theta_ddot)
    }

    pub fn forward_dynamics(&self, theta: &SVector<f64, N>, theta_dot: &SVector<f64, N>, tau: &SVector<f64, N>) -> SVector<f64, N> {
        self.model.forward_dynamics(theta, theta_dot, tau)
    }

    /// A diagonal nominal inertia `M̄` for the time-delay-estimation controllers, from the mass
    /// matrix at `theta` (a home pose): `M̄_i = c·M_ii`, with `c = 1/λ_max(M⁻¹ diag M)` so the
    /// eigenvalues of `M⁻¹M̄` lie in (0, 1], inside TDE's stability condition `‖1 − M⁻¹M̄‖ < 1`
    /// even where the joints are strongly coupled (`c = 1` for a decoupled arm). `c` is the
    /// smallest eigenvalue of `M` scaled to a unit diagonal.
    pub fn nominal_inertia(&self, theta: &SVector<f64, N>) -> SVector<f64, N> {
        let m = self.model.mass_matrix(theta);
        let d = m.diagonal();
        let inv_sqrt = d.map(|v| 1.0 / v.sqrt());
        let unit = SMatrix::<f64, N, N>::from_fn(|i, j| m[(i, j)] * inv_sqrt[i] * inv_sqrt[j]);
        // λ_min(unit) ∈ (0, 1] (its diagonal is 1) by bisection: the largest c with unit − c·1
        // still positive definite.
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..60 {
            let c = 0.5 * (lo + hi);
            let shifted = unit - SMatrix::<f64, N, N>::identity() * c;
            if crate::rbd::model::first_non_positive_pivot(&shifted, 0.0).is_none() {
                lo = c;
            } else {
                hi = c;
            }
        }
        d * lo
    }

    /// Joint friction `b θ̇ + Fc·tanh(θ̇/ω_c)`.
    #[inline]
    pub fn friction_torque(&self, theta_dot: &SVector<f64, N>) -> SVector<f64, N> {
        let w = self.coulomb_velocity;
        SVector::from_fn(|i, _| self.damping[i] * theta_dot[i] + self.friction[i] * (theta_dot[i] / w).tanh())
    }

    /// `θ̈` at time `t` (which decides whether the payload is on).
    #[inline]
    pub fn acceleration_at(
        &self,
        t: f64,
        theta: &SVector<f64, N>,
        theta_dot: &SVector<f64, N>,
        tau: &SVector<f64, N>,
        tau_d: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let applied = tau.zip_map(&self.tau_max, |t, m| t.clamp(-m, m));
        let net = applied - tau_d - self.friction_torque(theta_dot);
        self.model_at(t).forward_dynamics(theta, theta_dot, &net)
    }
}

fn payload_name(name: &'static str) -> &'static str {
    match name {
        "body.mass" => "payload.mass",
        "body.com" => "payload.com",
        _ => "payload.inertia",
    }
}

impl<const N: usize> Plant<N> for Arm<N> {
    /// The plant knows no time here: this is the arm at `t = 0` (payload on only if
    /// `t_on ≤ 0`). [`Plant::rk4`] and [`Plant::advance`] switch the payload on at the step
    /// whose midpoint passes `t_on` (the step boundary nearest it).
    fn acceleration(
        &self,
        theta: &SVector<f64, N>,
        theta_dot: &SVector<f64, N>,
        tau: &SVector<f64, N>,
        tau_d: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        self.acceleration_at(0.0, theta, theta_dot, tau, tau_d)
    }

    fn rk4<D>(&self, x: &State<N>, tau: &SVector<f64, N>, tau_d: &mut D, t: f64, h: f64) -> State<N>
    where
        D: FnMut(f64) -> SVector<f64, N>,
    {
        let mid = t + 0.5 * h;
        rk4_stages(x, tau_d, t, h, |_, theta, theta_dot, d| {
            self.acceleration_at(mid, theta, theta_dot, tau, d)
        })
    }
}

impl<const N: usize> crate::scenario::Vary for Arm<N> {
    /// Friction (viscous and Coulomb) scaled, and a point payload added at the tip frame (on from
    /// the start, on top of any payload the arm already has). Scaling the masses or lengths of a
    /// model file's bodies is not done here: it would need the chain's description, which the
    /// built arm does not keep, so it is refused rather than ignored.
    fn varied(&self, v: &crate::scenario::PlantVariation) -> Result<Self> {
        v.validate()?;
        for (name, value, nominal) in [
            ("plant.scale.mass", v.mass, 1.0),
            ("plant.scale.length", v.length, 1.0),
            ("plant.payload.radius", v.payload_radius, 0.0),
        ] {
            if value != nominal {
                return Err(crate::error::invalid(
                    name,
                    None,
                    value,
                    "cannot vary an arm from a model file (only plant.scale.friction and plant.payload.mass apply)",
                ));
            }
        }
        let mut arm = *self;
        arm.damping *= v.friction;
        arm.friction *= v.friction;
        if v.payload_mass > 0.0 {
            let extra = Inertia::point(v.payload_mass, Vector3::zeros());
            arm.model = arm.model.with_payload(&extra);
            if let Some((loaded, _)) = &mut arm.loaded {
                *loaded = loaded.with_payload(&extra);
            }
        }
        Ok(arm)
    }
}

//! [`Arm`]: any serial arm described by a [`ChainSpec`] as a [`Plant`], with the joint friction
//! and effort limits of its model and an optional payload switched on mid-run.

use nalgebra::{SMatrix, SVector, Vector3};

use crate::controller::{MltdeParams, PppdParams};
use crate::error::{Error, Result};
use crate::plant::{rk4_stages, Plant, State};
use crate::rbd::{ChainSpec, Inertia, Model, ModelParts};
use crate::scenario::{ControllerKind, ControllerSet};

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
    /// Position limits (rad or m) and velocity limits (rad/s or m/s); infinite where the model
    /// gives none. The plant does not enforce them; they bound a starter scenario's reference.
    lower: SVector<f64, N>,
    upper: SVector<f64, N>,
    velocity: SVector<f64, N>,
    coulomb_velocity: f64,
}

/// Every number of an [`Arm`] as it holds it ([`Arm::parts`], [`Arm::from_parts`]): what a
/// resolved-scenario file writes, so that a binary reads back the very arm a scenario file made.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmParts<const N: usize> {
    pub model: ModelParts<N>,
    /// The model with the payload added, and when it is switched on (s).
    pub loaded: Option<(ModelParts<N>, f64)>,
    pub damping: SVector<f64, N>,
    pub friction: SVector<f64, N>,
    pub tau_max: SVector<f64, N>,
    pub lower: SVector<f64, N>,
    pub upper: SVector<f64, N>,
    pub velocity: SVector<f64, N>,
    pub coulomb_velocity: f64,
}

fn model_err(joint: usize, name: &'static str, value: f64, rule: &'static str) -> Error {
    Error::InvalidModel { joint, name, value, rule }
}

/// The rules of joint `i`'s `[damping, friction, effort, lower, upper, velocity]`.
fn check_joint(i: usize, [damping, friction, effort, lower, upper, velocity]: [f64; 6]) -> Result<()> {
    if !(damping.is_finite() && damping >= 0.0) {
        return Err(model_err(i, "damping", damping, "must be finite and ≥ 0"));
    }
    if !(friction.is_finite() && friction >= 0.0) {
        return Err(model_err(i, "friction", friction, "must be finite and ≥ 0"));
    }
    if effort.is_nan() || effort <= 0.0 {
        return Err(model_err(i, "effort", effort, "must be > 0 (infinite for no limit)"));
    }
    if lower.is_nan() || upper.is_nan() || lower > upper {
        return Err(model_err(i, "lower", lower, "position limits must satisfy lower ≤ upper"));
    }
    if velocity.is_nan() || velocity <= 0.0 {
        return Err(model_err(i, "velocity", velocity, "must be > 0 (infinite for no limit)"));
    }
    Ok(())
}

fn check_coulomb_velocity(w: f64) -> Result<()> {
    if w.is_finite() && w > 0.0 {
        Ok(())
    } else {
        Err(crate::error::invalid("coulomb_velocity", None, w, "must be finite and > 0"))
    }
}

fn check_t_on(t_on: f64) -> Result<()> {
    if t_on.is_nan() || t_on == f64::INFINITY {
        Err(crate::error::invalid(
            "payload.t_on",
            None,
            t_on,
            "must be a time (−∞ for from the start)",
        ))
    } else {
        Ok(())
    }
}

impl<const N: usize> Arm<N> {
    /// Builds the arm. Errors name the joint (from 0), the parameter and the rule; a spec with
    /// a joint count other than `N` is refused.
    pub fn new(spec: &ChainSpec, options: ArmOptions) -> Result<Self> {
        let model = Model::new(spec, options.gravity)?;
        let mut damping = SVector::zeros();
        let mut friction = SVector::zeros();
        let mut tau_max = SVector::zeros();
        let (mut lower, mut upper, mut velocity) = (SVector::zeros(), SVector::zeros(), SVector::zeros());
        for (i, j) in spec.joints.iter().enumerate() {
            check_joint(i, [j.damping, j.friction, j.effort, j.lower, j.upper, j.velocity])?;
            damping[i] = j.damping;
            friction[i] = j.friction;
            tau_max[i] = j.effort;
            lower[i] = j.lower;
            upper[i] = j.upper;
            velocity[i] = j.velocity;
        }
        let w = options.coulomb_velocity;
        check_coulomb_velocity(w)?;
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
                check_t_on(p.t_on)?;
                Some((model.with_payload(&p.inertia), p.t_on))
            }
        };
        Ok(Self {
            model,
            loaded,
            damping,
            friction,
            tau_max,
            lower,
            upper,
            velocity,
            coulomb_velocity: w,
        })
    }

    /// Every number of the arm (see [`ArmParts`]).
    pub fn parts(&self) -> ArmParts<N> {
        ArmParts {
            model: self.model.parts(),
            loaded: self.loaded.map(|(m, t)| (m.parts(), t)),
            damping: self.damping,
            friction: self.friction,
            tau_max: self.tau_max,
            lower: self.lower,
            upper: self.upper,
            velocity: self.velocity,
            coulomb_velocity: self.coulomb_velocity,
        }
    }

    /// The arm [`Arm::parts`] gave, with the checks [`Arm::new`] makes of the same numbers.
    pub fn from_parts(p: &ArmParts<N>) -> Result<Self> {
        let model = Model::from_parts(&p.model)?;
        let loaded = match &p.loaded {
            None => None,
            Some((m, t_on)) => {
                check_t_on(*t_on)?;
                Some((Model::from_parts(m)?, *t_on))
            }
        };
        for i in 0..N {
            check_joint(
                i,
                [p.damping[i], p.friction[i], p.tau_max[i], p.lower[i], p.upper[i], p.velocity[i]],
            )?;
        }
        let w = p.coulomb_velocity;
        check_coulomb_velocity(w)?;
        Ok(Self {
            model,
            loaded,
            damping: p.damping,
            friction: p.friction,
            tau_max: p.tau_max,
            lower: p.lower,
            upper: p.upper,
            velocity: p.velocity,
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

    /// Position limits `(lower, upper)` (rad or m); infinite where the model gives none.
    pub fn position_limits(&self) -> (SVector<f64, N>, SVector<f64, N>) {
        (self.lower, self.upper)
    }

    /// Velocity limits (rad/s or m/s); infinite where the model gives none.
    pub fn velocity_limits(&self) -> SVector<f64, N> {
        self.velocity
    }

    /// Rotor inertia per joint (kg·m² or kg), on the mass matrix's diagonal; 0 where none is set.
    pub fn armature(&self) -> SVector<f64, N> {
        self.model.armature()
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

    /// A diagonal nominal inertia `M̄` for the time-delay-estimation controllers at `theta`
    /// (a home pose): [`tde_m_bar`] of the mass matrix there.
    pub fn nominal_inertia(&self, theta: &SVector<f64, N>) -> SVector<f64, N> {
        tde_m_bar(&self.model.mass_matrix(theta))
    }

    /// Every controller parameter the model sets (docs/model.md §5.4), from the mass matrix at
    /// `theta` (the initial pose), without any payload. Refused if `theta` is not finite.
    pub fn model_gains(&self, theta: &SVector<f64, N>) -> Result<ModelGains<N>> {
        if let Some(i) = theta.iter().position(|v| !v.is_finite()) {
            return Err(crate::error::invalid("theta", Some(i), theta[i], "must be finite"));
        }
        Ok(ModelGains::from_mass_matrix(&self.model.mass_matrix(theta)))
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

/// PPPD's PD bandwidth `ω` on an arm from a model file (rad/s): critically damped, about Table 2's
/// on the paper's joint 2 (45 rad/s, damping ratio 1.1).
pub const PPPD_OMEGA: f64 = 40.0;
/// The bandwidth `ω_ε` of PPPD's funnel term near its final bound on such an arm (rad/s): 0.2 rad
/// per 1 ms sample, well inside the sampled loop's limit.
pub const PPPD_OMEGA_EPS: f64 = 200.0;

/// `c`: the smallest eigenvalue of the mass matrix `m` scaled to a unit diagonal, in (0, 1]
/// (1 for decoupled joints, small where joints are strongly coupled).
pub fn coupling<const N: usize>(m: &SMatrix<f64, N, N>) -> f64 {
    let inv_sqrt = m.diagonal().map(|v| 1.0 / v.sqrt());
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
    lo
}

/// Rule of `M̄` (RLTDE, Proposed) and `M̄⁻` (MLTDE): `M̄_i = c·M_ii` with `c` = [`coupling`], so
/// the eigenvalues of `M⁻¹M̄` lie in (0, 1], inside TDE's stability condition `‖1 − M⁻¹M̄‖ < 1`
/// even where the joints are strongly coupled (`c = 1` for a decoupled arm).
pub fn tde_m_bar<const N: usize>(m: &SMatrix<f64, N, N>) -> SVector<f64, N> {
    m.diagonal() * coupling(m)
}

/// Rule of MLTDE's learning rate `α` (kg·m²·s²/rad², an inertia per squared sliding rate): Table
/// 2's rate relative to Table 2's `M̄⁻`, times this arm's `M̄⁻`, so the learned inertia moves by
/// the same fraction of itself as on the paper's arm (`α_i = α_T2,i · M̄⁻_i / M̄⁻_T2,i`).
pub fn mltde_alpha<const N: usize>(m_bar_min: &SVector<f64, N>) -> SVector<f64, N> {
    let t2 = MltdeParams::<N>::default();
    SVector::from_fn(|i, _| t2.alpha[i] / t2.m_bar_min[i] * m_bar_min[i])
}

/// Rule of PPPD's `Kp`: `M_ii ω²` (`ω =` [`PPPD_OMEGA`]), with `M_ii` the joint's inertia with the
/// others held.
pub fn pppd_kp<const N: usize>(m_ii: &SVector<f64, N>) -> SVector<f64, N> {
    m_ii * PPPD_OMEGA.powi(2)
}

/// Rule of PPPD's `Kv`: `2 M_ii ω`, critically damping [`pppd_kp`].
pub fn pppd_kv<const N: usize>(m_ii: &SVector<f64, N>) -> SVector<f64, N> {
    m_ii * (2.0 * PPPD_OMEGA)
}

/// Rule of PPPD's `Kε`: `M_ii (ω_ε ρ∞)²/4` (`ω_ε =` [`PPPD_OMEGA_EPS`]), which makes the funnel
/// term's stiffness near its final bound, `4 Kε/ρ∞²`, equal to `M_ii ω_ε²`.
pub fn pppd_k_eps<const N: usize>(m_ii: &SVector<f64, N>, rho_inf: &SVector<f64, N>) -> SVector<f64, N> {
    m_ii.zip_map(rho_inf, |m, r| m * (PPPD_OMEGA_EPS * r).powi(2) / 4.0)
}

/// The controller parameters an arm's model sets, per joint (docs/model.md §5.4); every other
/// parameter keeps Table 2 (accelerations per unit error, which carry over from arm to arm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelGains<const N: usize> {
    /// `diag M(θ0)` (kg·m² or kg).
    pub joint_inertia: SVector<f64, N>,
    /// [`coupling`] of `M(θ0)`.
    pub coupling: f64,
    /// [`tde_m_bar`]: RLTDE's and Proposed's `m_bar`, MLTDE's `m_bar_min`.
    pub m_bar: SVector<f64, N>,
    /// [`mltde_alpha`].
    pub mltde_alpha: SVector<f64, N>,
    /// [`pppd_kp`], [`pppd_kv`], [`pppd_k_eps`] (at Table 2's `ρ∞`).
    pub pppd_kp: SVector<f64, N>,
    pub pppd_kv: SVector<f64, N>,
    pub pppd_k_eps: SVector<f64, N>,
}

/// Each model-derived parameter: the controller, its parameter name and the rule in words.
pub const MODEL_RULES: &[(ControllerKind, &str, &str)] = &[
    (
        ControllerKind::Rltde,
        "m_bar",
        "c·M_ii(θ0), c = smallest eigenvalue of M(θ0) scaled to a unit diagonal",
    ),
    (
        ControllerKind::Mltde,
        "m_bar_min",
        "c·M_ii(θ0), c = smallest eigenvalue of M(θ0) scaled to a unit diagonal",
    ),
    (ControllerKind::Mltde, "alpha", "Table 2's alpha/m_bar_min times this m_bar_min"),
    (ControllerKind::Pppd, "kv", "2·M_ii(θ0)·ω, ω = 40 rad/s"),
    (ControllerKind::Pppd, "kp", "M_ii(θ0)·ω², ω = 40 rad/s"),
    (ControllerKind::Pppd, "k_eps", "M_ii(θ0)·(ω_ε·ρ∞)²/4, ω_ε = 200 rad/s, Table 2's ρ∞"),
    (
        ControllerKind::Proposed,
        "m_bar",
        "c·M_ii(θ0), c = smallest eigenvalue of M(θ0) scaled to a unit diagonal",
    ),
];

impl<const N: usize> ModelGains<N> {
    /// The rules applied to the mass matrix `m` at the initial pose.
    pub fn from_mass_matrix(m: &SMatrix<f64, N, N>) -> Self {
        let d = m.diagonal();
        let m_bar = tde_m_bar(m);
        Self {
            joint_inertia: d,
            coupling: coupling(m),
            m_bar,
            mltde_alpha: mltde_alpha(&m_bar),
            pppd_kp: pppd_kp(&d),
            pppd_kv: pppd_kv(&d),
            pppd_k_eps: pppd_k_eps(&d, &PppdParams::<N>::default().rho_inf),
        }
    }

    /// The value of one entry of [`MODEL_RULES`]; `None` for a parameter no rule sets.
    pub fn value(&self, kind: ControllerKind, param: &str) -> Option<SVector<f64, N>> {
        match (kind, param) {
            (ControllerKind::Rltde | ControllerKind::Proposed, "m_bar") | (ControllerKind::Mltde, "m_bar_min") => Some(self.m_bar),
            (ControllerKind::Mltde, "alpha") => Some(self.mltde_alpha),
            (ControllerKind::Pppd, "kp") => Some(self.pppd_kp),
            (ControllerKind::Pppd, "kv") => Some(self.pppd_kv),
            (ControllerKind::Pppd, "k_eps") => Some(self.pppd_k_eps),
            _ => None,
        }
    }

    /// Table 2 for all four controllers with these model-derived parameters, the loop's sample
    /// time and output limit.
    pub fn controllers(&self, ts: f64, tau_max: SVector<f64, N>) -> ControllerSet<N> {
        let mut set = ControllerSet::<N>::default();
        set.proposed.m_bar = self.m_bar;
        set.rltde.m_bar = self.m_bar;
        set.mltde.m_bar_min = self.m_bar;
        set.mltde.alpha = self.mltde_alpha;
        set.pppd.kp = self.pppd_kp;
        set.pppd.kv = self.pppd_kv;
        set.pppd.k_eps = self.pppd_k_eps;
        set.with_loop(ts, tau_max)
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

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix2, Vector2};

    use super::*;

    #[test]
    fn decoupled_joints_keep_their_inertia_and_coupled_ones_are_scaled_by_c() {
        let g = ModelGains::from_mass_matrix(&Matrix2::new(2.0, 0.0, 0.0, 0.5));
        assert!((g.coupling - 1.0).abs() < 1e-12);
        assert!((g.m_bar - Vector2::new(2.0, 0.5)).norm() < 1e-12);
        // Unit-diagonal form [[1, 0.5], [0.5, 1]]: eigenvalues 0.5 and 1.5.
        let g = ModelGains::from_mass_matrix(&Matrix2::new(4.0, 1.0, 1.0, 1.0));
        assert!((g.coupling - 0.5).abs() < 1e-12, "{}", g.coupling);
        assert!((g.m_bar - Vector2::new(2.0, 0.5)).norm() < 1e-12);
        // M⁻¹M̄ has every eigenvalue in (0, 1].
        let m = Matrix2::new(4.0, 1.0, 1.0, 1.0);
        let eig = (m.try_inverse().unwrap() * Matrix2::from_diagonal(&g.m_bar)).eigenvalues().unwrap();
        assert!(eig.iter().all(|&l| l > 0.0 && l <= 1.0 + 1e-9), "{eig}");
    }

    #[test]
    fn the_rules_give_table_2_on_table_2s_inertia_and_scale_with_inertia() {
        let t2 = MltdeParams::<2>::default();
        assert_eq!(mltde_alpha(&t2.m_bar_min), t2.alpha);
        assert!((mltde_alpha(&(t2.m_bar_min * 30.0)) - t2.alpha * 30.0).norm() < 1e-15);
        let m_ii = Vector2::new(0.5, 0.02);
        assert_eq!(pppd_kp(&m_ii), m_ii * 1600.0);
        assert_eq!(pppd_kv(&m_ii), m_ii * 80.0);
        let rho = PppdParams::<2>::default().rho_inf;
        let k_eps = pppd_k_eps(&m_ii, &rho);
        // The funnel stiffness near ρ∞, 4 Kε/ρ∞², is M_ii ω_ε².
        for i in 0..2 {
            assert!((4.0 * k_eps[i] / rho[i].powi(2) - m_ii[i] * 200f64.powi(2)).abs() < 1e-9);
        }
    }

    #[test]
    fn every_rule_has_a_value_and_lands_in_the_controller_set() {
        let g = ModelGains::from_mass_matrix(&Matrix2::new(4.0, 1.0, 1.0, 1.0));
        let set = g.controllers(2e-3, Vector2::new(50.0, 20.0));
        for &(kind, param, _) in MODEL_RULES {
            let v = g.value(kind, param).unwrap_or_else(|| panic!("{kind:?} {param}"));
            match set.param(kind, param) {
                Some(crate::controller::ParamRef::PerJoint(x)) => assert_eq!(*x, v),
                other => panic!("{param}: {other:?}"),
            }
        }
        assert_eq!(set.pppd.ts, 2e-3);
        assert_eq!(set.mltde.tau_max, Vector2::new(50.0, 20.0));
        assert!(g.value(ControllerKind::Proposed, "k0_bar").is_none());
    }
}

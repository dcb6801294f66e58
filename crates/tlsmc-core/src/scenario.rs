//! The scenarios of docs/model.md §7 as ready constructors, each with the four controllers' parameters
//! it runs them with, and [`AnyController`] to pick one by name.

use core::f64::consts::PI;

use nalgebra::{SVector, Vector1, Vector2};

use crate::controller::{
    Controller, Measurement, Mltde, MltdeParams, NamedParams, ParamMut, ParamRef, Pppd, PppdParams, Proposed, ProposedParams, Reference,
    Rltde, RltdeParams, Telemetry,
};
use crate::disturbance::{Pulse, PulseTrain};
use crate::error::{invalid, Result};
use crate::plant::{JointOne, JointOneParams, Plant, State, TwoLink, TwoLinkParams};
use crate::reference::{Planned, Sinusoid};
use crate::sensor::{Imperfections, SensorModel, PAPER_ENCODER_PPR};
use crate::sim::{simulate_metrics, simulate_with_progress, Metrics, Record, RunError, SimConfig};

/// The four controllers of the paper, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    Proposed,
    Rltde,
    Mltde,
    Pppd,
}

impl ControllerKind {
    /// In the order of the paper's Table 3.
    pub const ALL: [ControllerKind; 4] = [Self::Rltde, Self::Pppd, Self::Mltde, Self::Proposed];

    pub fn name(self) -> &'static str {
        match self {
            Self::Proposed => "Proposed",
            Self::Rltde => "RLTDE",
            Self::Mltde => "MLTDE",
            Self::Pppd => "PPPD",
        }
    }

    /// Parses a name case-insensitively ("proposed", "RLTDE", …).
    pub fn parse(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|k| k.name().eq_ignore_ascii_case(name))
    }

    /// The rule a controller name follows, for the error that refuses one:
    /// `"must be one of RLTDE, PPPD, MLTDE, Proposed"`.
    pub fn rule() -> String {
        format!("must be one of {}", Self::ALL.map(Self::name).join(", "))
    }

    /// The names of this controller's parameters, in declaration order.
    pub fn param_names(self) -> &'static [&'static str] {
        match self {
            Self::Proposed => <ProposedParams<1> as NamedParams<1>>::NAMES,
            Self::Rltde => <RltdeParams<1> as NamedParams<1>>::NAMES,
            Self::Mltde => <MltdeParams<1> as NamedParams<1>>::NAMES,
            Self::Pppd => <PppdParams<1> as NamedParams<1>>::NAMES,
        }
    }
}

/// The parameters of all four controllers for one scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControllerSet<const N: usize> {
    pub proposed: ProposedParams<N>,
    pub rltde: RltdeParams<N>,
    pub mltde: MltdeParams<N>,
    pub pppd: PppdParams<N>,
}

impl<const N: usize> Default for ControllerSet<N> {
    /// Table 2 for every controller.
    fn default() -> Self {
        Self {
            proposed: ProposedParams::default(),
            rltde: RltdeParams::default(),
            mltde: MltdeParams::default(),
            pppd: PppdParams::default(),
        }
    }
}

impl<const N: usize> ControllerSet<N> {
    /// Sets the sample time and output limit of all four.
    #[must_use]
    pub fn with_loop(mut self, ts: f64, tau_max: SVector<f64, N>) -> Self {
        self.proposed.ts = ts;
        self.rltde.ts = ts;
        self.mltde.ts = ts;
        self.pppd.ts = ts;
        self.proposed.tau_max = tau_max;
        self.rltde.tau_max = tau_max;
        self.mltde.tau_max = tau_max;
        self.pppd.tau_max = tau_max;
        self
    }

    /// Parameter `name` of controller `kind`, to set; `None` if `kind` has no such parameter.
    pub fn param_mut(&mut self, kind: ControllerKind, name: &str) -> Option<ParamMut<'_, N>> {
        match kind {
            ControllerKind::Proposed => self.proposed.param_mut(name),
            ControllerKind::Rltde => self.rltde.param_mut(name),
            ControllerKind::Mltde => self.mltde.param_mut(name),
            ControllerKind::Pppd => self.pppd.param_mut(name),
        }
    }

    /// Parameter `name` of controller `kind`; `None` if `kind` has no such parameter.
    pub fn param(&self, kind: ControllerKind, name: &str) -> Option<ParamRef<'_, N>> {
        match kind {
            ControllerKind::Proposed => self.proposed.param(name),
            ControllerKind::Rltde => self.rltde.param(name),
            ControllerKind::Mltde => self.mltde.param(name),
            ControllerKind::Pppd => self.pppd.param(name),
        }
    }

    pub fn build(&self, kind: ControllerKind) -> Result<AnyController<N>> {
        Ok(match kind {
            ControllerKind::Proposed => AnyController::Proposed(Proposed::new(self.proposed)?),
            ControllerKind::Rltde => AnyController::Rltde(Rltde::new(self.rltde)?),
            ControllerKind::Mltde => AnyController::Mltde(Mltde::new(self.mltde)?),
            ControllerKind::Pppd => AnyController::Pppd(Pppd::new(self.pppd)?),
        })
    }
}

/// One of the four controllers, dispatched by `match` (no allocation, no vtable).
#[derive(Clone, Debug, PartialEq)]
pub enum AnyController<const N: usize> {
    Proposed(Proposed<N>),
    Rltde(Rltde<N>),
    Mltde(Mltde<N>),
    Pppd(Pppd<N>),
}

macro_rules! dispatch {
    ($self:expr, $c:ident => $body:expr) => {
        match $self {
            AnyController::Proposed($c) => $body,
            AnyController::Rltde($c) => $body,
            AnyController::Mltde($c) => $body,
            AnyController::Pppd($c) => $body,
        }
    };
}

impl<const N: usize> Controller<N> for AnyController<N> {
    fn name(&self) -> &'static str {
        dispatch!(self, c => c.name())
    }
    fn step(&mut self, t: f64, y: &Measurement<N>, r: &Reference<N>) -> Result<SVector<f64, N>> {
        dispatch!(self, c => c.step(t, y, r))
    }
    fn set_applied_torque(&mut self, tau: &SVector<f64, N>) {
        dispatch!(self, c => c.set_applied_torque(tau));
    }
    fn reset(&mut self) {
        dispatch!(self, c => c.reset());
    }
    fn telemetry(&self) -> Telemetry<N> {
        dispatch!(self, c => c.telemetry())
    }
    fn gain_names(&self) -> &'static [&'static str] {
        dispatch!(self, c => c.gain_names())
    }
    fn sample_time(&self) -> f64 {
        dispatch!(self, c => c.sample_time())
    }
    fn torque_limit(&self) -> SVector<f64, N> {
        dispatch!(self, c => c.torque_limit())
    }
}

/// A complete closed-loop experiment: plant, reference, disturbance, loop and controllers.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario<const N: usize, P> {
    pub name: String,
    pub plant: P,
    /// The sinusoid, after a start move when the scenario has one.
    pub reference: Planned<N>,
    pub disturbance: PulseTrain<N>,
    pub config: SimConfig<N>,
    pub controllers: ControllerSet<N>,
}

impl<const N: usize, P: Plant<N>> Scenario<N, P> {
    /// Runs one controller through the scenario. On an error the samples recorded up to it
    /// come back with it.
    pub fn run(&self, kind: ControllerKind) -> core::result::Result<Record<N>, RunError<N>> {
        self.run_with_progress(kind, &mut |_, _| true)
    }

    pub fn run_with_progress(
        &self,
        kind: ControllerKind,
        progress: &mut dyn FnMut(usize, usize) -> bool,
    ) -> core::result::Result<Record<N>, RunError<N>> {
        let mut c = self.controllers.build(kind).map_err(|error| RunError {
            error,
            record: Box::new(Record::empty(kind.name())),
        })?;
        simulate_with_progress(&self.plant, &mut c, &self.reference, &self.disturbance, &self.config, progress)
    }

    /// Runs one controller keeping only the [`Metrics`] over `window` (no record allocated).
    pub fn run_metrics(
        &self,
        kind: ControllerKind,
        window: (f64, f64),
        progress: &mut dyn FnMut(usize, usize) -> bool,
    ) -> Result<Metrics<N>> {
        let mut c = self.controllers.build(kind)?;
        simulate_metrics(
            &self.plant,
            &mut c,
            &self.reference,
            &self.disturbance,
            &self.config,
            window,
            progress,
        )
    }
}

/// A plant that is not the nominal one: its parameters scaled and a payload added. `Default`
/// is the nominal plant. What each factor scales is the plant's own business (see [`Vary`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlantVariation {
    /// Factor on every mass (and inertia).
    pub mass: f64,
    /// Factor on every length.
    pub length: f64,
    /// Factor on every friction coefficient.
    pub friction: f64,
    /// A point mass carried at the end effector (kg).
    pub payload_mass: f64,
    /// For a single joint with no link length: the payload's distance from the axis (m).
    pub payload_radius: f64,
}

impl Default for PlantVariation {
    fn default() -> Self {
        Self {
            mass: 1.0,
            length: 1.0,
            friction: 1.0,
            payload_mass: 0.0,
            payload_radius: 0.0,
        }
    }
}

impl PlantVariation {
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [("plant.scale.mass", self.mass), ("plant.scale.length", self.length)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(
                    name,
                    None,
                    v,
                    "must be finite and > 0 (a plant needs positive masses and lengths)",
                ));
            }
        }
        for (name, v) in [
            ("plant.scale.friction", self.friction),
            ("plant.payload.mass", self.payload_mass),
            ("plant.payload.radius", self.payload_radius),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(name, None, v, "must be finite and ≥ 0"));
            }
        }
        Ok(())
    }
}

/// A plant that can be varied by a [`PlantVariation`].
pub trait Vary: Sized {
    /// This plant with the variation applied, checked as a new plant is.
    fn varied(&self, v: &PlantVariation) -> Result<Self>;
}

impl Vary for TwoLink {
    /// Masses `m1, m2` and lengths `l1, l2` scaled, friction `a1, a2` scaled; the payload is a
    /// point mass at the tip of link 2, where the model's `m2` sits, so it adds to `m2`.
    fn varied(&self, v: &PlantVariation) -> Result<Self> {
        v.validate()?;
        let p = *self.params();
        TwoLink::new(TwoLinkParams {
            l1: p.l1 * v.length,
            l2: p.l2 * v.length,
            m1: p.m1 * v.mass,
            m2: p.m2 * v.mass + v.payload_mass,
            a1: p.a1 * v.friction,
            a2: p.a2 * v.friction,
            g: p.g,
        })
    }
}

impl Vary for JointOne {
    /// The inertia scales with mass × length² (a rigid body of the same shape), plus the payload
    /// `m_p r_p²`; viscous and Coulomb friction `b, fc` scale with `friction`.
    fn varied(&self, v: &PlantVariation) -> Result<Self> {
        v.validate()?;
        let p = *self.params();
        JointOne::new(JointOneParams {
            j: p.j * v.mass * v.length * v.length + v.payload_mass * v.payload_radius * v.payload_radius,
            b: p.b * v.friction,
            fc: p.fc * v.friction,
            omega_c: p.omega_c,
        })
    }
}

/// Sample time of every built-in scenario, in s (docs/model.md §6).
pub const TS: f64 = 1e-3;
/// RK4 substeps per sample in every built-in scenario (docs/model.md §6).
pub const SUBSTEPS: u32 = 5;

/// `sim1`: the 2-DOF arm tracking `[0.6 sin(0.5πt), 0.5 cos(0.5πt)]` from `[0.1, 0.4]`, 10 s.
pub fn sim1() -> Scenario<2, TwoLink> {
    let tau_max = Vector2::new(200.0, 200.0);
    Scenario {
        name: "sim1".into(),
        plant: TwoLink::default(),
        reference: Sinusoid {
            amplitude: Vector2::new(0.6, 0.5),
            omega: Vector2::new(0.5 * PI, 0.5 * PI),
            phase: Vector2::new(0.0, 0.5 * PI),
            offset: Vector2::zeros(),
        }
        .into(),
        disturbance: PulseTrain::none(),
        config: SimConfig {
            ts: TS,
            substeps: SUBSTEPS,
            duration: 10.0,
            tau_max,
            initial: State::new(Vector2::new(0.1, 0.4), Vector2::zeros()),
            sensor: SensorModel::Ideal,
            imperfections: Imperfections::default(),
        },
        controllers: ControllerSet::default().with_loop(TS, tau_max),
    }
}

/// `sim2`: `sim1` with `τ_d2 = 100 N·m` for `6.0 ≤ t < 6.2 s`.
pub fn sim2() -> Scenario<2, TwoLink> {
    Scenario {
        name: "sim2".into(),
        disturbance: PulseTrain::from_sorted_valid(vec![Pulse {
            joint: 1,
            start: 6.0,
            width: 0.2,
            amplitude: 100.0,
        }]),
        ..sim1()
    }
}

/// Controller parameters for the joint-1 target **[reading]**: the paper gives none.
///
/// Every controller keeps its Table 2 joint-1 values except where the plant forces a change:
/// - the TDE inertia `M̄ = 0.02` for the three TDE controllers (docs/model.md §7: `0 < M̄ < 2J`, and
///   the same nominal inertia for all three keeps the comparison fair);
/// - the output limit of the target, 30 N·m.
pub fn joint1_controllers() -> ControllerSet<1> {
    let mut set = ControllerSet::<1>::default().with_loop(TS, Vector1::new(JOINT1_TAU_MAX));
    set.proposed.m_bar = Vector1::new(0.02);
    set.rltde.m_bar = Vector1::new(0.02);
    set.mltde.m_bar_min = Vector1::new(0.02);
    set
}

/// Torque limit of the joint-1 target (docs/model.md §3), N·m.
pub const JOINT1_TAU_MAX: f64 = 30.0;
/// Velocity filter of the joint-1 scenarios (docs/model.md §7), Hz.
pub const JOINT1_CUTOFF_HZ: f64 = 50.0;

/// `experiment`: the joint-1 target with a 5760 ppr encoder tracking `30° sin(0.3πt)`, 10 s.
pub fn experiment() -> Scenario<1, JointOne> {
    Scenario {
        name: "experiment".into(),
        plant: JointOne::default(),
        reference: Sinusoid {
            amplitude: Vector1::new(30f64.to_radians()),
            omega: Vector1::new(0.3 * PI),
            phase: Vector1::zeros(),
            offset: Vector1::zeros(),
        }
        .into(),
        disturbance: PulseTrain::none(),
        config: SimConfig {
            ts: TS,
            substeps: SUBSTEPS,
            duration: 10.0,
            tau_max: Vector1::new(JOINT1_TAU_MAX),
            initial: State::new(Vector1::zeros(), Vector1::zeros()),
            sensor: SensorModel::encoder(PAPER_ENCODER_PPR, JOINT1_CUTOFF_HZ),
            imperfections: Imperfections::default(),
        },
        controllers: joint1_controllers(),
    }
}

/// Rate, amplitude and width range of the `long-run` disturbance pulses (docs/model.md §7).
pub const LONG_RUN_RATE: f64 = 0.2;
pub const LONG_RUN_AMPLITUDE: f64 = 10.0;
pub const LONG_RUN_WIDTH: (f64, f64) = (0.05, 0.5);

/// `long-run`: `experiment` for `duration` s with seeded random disturbance pulses.
pub fn long_run(duration: f64, seed: u64) -> Result<Scenario<1, JointOne>> {
    let base = experiment();
    let config = SimConfig { duration, ..base.config };
    // The run's caps first: drawing the pulses of an absurd duration would itself exhaust memory.
    config.validate()?;
    let disturbance = PulseTrain::poisson(0, LONG_RUN_RATE, LONG_RUN_AMPLITUDE, LONG_RUN_WIDTH, duration, seed)?;
    Ok(Scenario {
        name: "long-run".into(),
        disturbance,
        config,
        ..base
    })
}

/// Bounds of the `long-run-bounded` option: `|ǩ0| ≤ 1`, `|ǩ1| ≤ 15`, `|ǩ2| ≤ 15`. Chosen below
/// the peaks the paper's unbounded law reaches in `long-run` (about 1.5, 25 and 23.5 over
/// 3600 s, seed 0) so that the projection is really active.
pub const LONG_RUN_GAIN_BOUNDS: [f64; 3] = [1.0, 15.0, 15.0];

/// `long-run` with the proposed controller's gain bounds ([`LONG_RUN_GAIN_BOUNDS`]) switched on.
pub fn long_run_bounded(duration: f64, seed: u64) -> Result<Scenario<1, JointOne>> {
    let mut s = long_run(duration, seed)?;
    s.name = "long-run-bounded".into();
    let [b0, b1, b2] = LONG_RUN_GAIN_BOUNDS;
    s.controllers.proposed.k0_var_max = Some(Vector1::new(b0));
    s.controllers.proposed.k1_var_max = Some(Vector1::new(b1));
    s.controllers.proposed.k2_var_max = Some(Vector1::new(b2));
    Ok(s)
}

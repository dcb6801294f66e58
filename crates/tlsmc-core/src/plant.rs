//! Plants: the 2-DOF arm of Appendix C (docs/model.md §2), the joint-1 target (docs/model.md §3), and the RK4
//! integrator the sampled-data simulation and the virtual target share.
#![allow(non_snake_case)]
// The 2-DOF arm's RK4 stages must inline into one another: a call's spills sit on the step's
// serial chain of operations and cost ~10 % of a run (measured; BENCHMARKS.md, issue 9 lanes).
#![allow(clippy::inline_always)]

use nalgebra::{Matrix2, SVector, Vector1, Vector2};

use crate::sim_lanes::{Lanes, Pair, Simd};

use crate::error::{check_non_negative, check_positive, Result};

/// A rigid-body plant with `N` joints: `M(θ)θ̈ + h(θ, θ̇) + τ_d = τ`, solved for `θ̈`.
///
/// Implement it for your own arm to run any controller of this crate against it.
pub trait Plant<const N: usize> {
    /// Joint acceleration for position `theta`, velocity `theta_dot`, applied torque `tau` and
    /// disturbance torque `tau_d` (which enters on the left of eq. (1), i.e. opposes `tau`).
    fn acceleration(
        &self,
        theta: &SVector<f64, N>,
        theta_dot: &SVector<f64, N>,
        tau: &SVector<f64, N>,
        tau_d: &SVector<f64, N>,
    ) -> SVector<f64, N>;

    /// One RK4 step (see [`rk4_step`]). Override it to share work between the four stages, as
    /// [`TwoLink`] does with its trigonometry; the result must be the same RK4 step.
    fn rk4<D>(&self, x: &State<N>, tau: &SVector<f64, N>, tau_d: &mut D, t: f64, h: f64) -> State<N>
    where
        Self: Sized,
        D: FnMut(f64) -> SVector<f64, N>,
    {
        rk4_stages(x, tau_d, t, h, |_, theta, theta_dot, d| self.acceleration(theta, theta_dot, tau, d))
    }

    /// `substeps` RK4 steps of length `h` from time `t`: one zero-order-hold interval of the
    /// simulation. Override it to carry work from one substep to the next.
    fn advance<D>(&self, x: &State<N>, tau: &SVector<f64, N>, tau_d: &mut D, t: f64, h: f64, substeps: u32) -> State<N>
    where
        Self: Sized,
        D: FnMut(f64) -> SVector<f64, N>,
    {
        let mut x = *x;
        for j in 0..substeps {
            x = self.rk4(&x, tau, tau_d, t + f64::from(j) * h, h);
        }
        x
    }

    /// [`Plant::advance`] of `L` independent runs at once (lane `l`: `plants[l]` from `x[l]`
    /// under `tau[l]`, disturbance `tau_d(l, t)`), each lane the same numbers as its own
    /// `advance`. Override it to interleave the lanes' arithmetic: one run's RK4 is a serial
    /// chain of dependent operations that leaves most of a core idle, and `L` chains side by side
    /// fill it (as [`TwoLink`] does). The default runs the lanes one after another.
    fn advance_lanes<const L: usize, D>(
        plants: [&Self; L],
        x: &[State<N>; L],
        tau: &[SVector<f64, N>; L],
        tau_d: &mut D,
        t: f64,
        h: f64,
        substeps: u32,
    ) -> [State<N>; L]
    where
        Self: Sized,
        D: FnMut(usize, f64) -> SVector<f64, N>,
    {
        core::array::from_fn(|l| plants[l].advance(&x[l], &tau[l], &mut |t| tau_d(l, t), t, h, substeps))
    }
}

/// Joint positions and velocities.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<const N: usize> {
    pub theta: SVector<f64, N>,
    pub theta_dot: SVector<f64, N>,
}

impl<const N: usize> State<N> {
    pub fn new(theta: SVector<f64, N>, theta_dot: SVector<f64, N>) -> Self {
        Self { theta, theta_dot }
    }

    pub fn is_finite(&self) -> bool {
        self.theta.iter().chain(self.theta_dot.iter()).all(|v| v.is_finite())
    }
}

/// One classical RK4 step of length `h` from time `t`, with `tau` held (zero-order hold) and the
/// disturbance `tau_d(t)` evaluated at each stage time.
pub fn rk4_step<const N: usize, P, D>(plant: &P, x: &State<N>, tau: &SVector<f64, N>, tau_d: &mut D, t: f64, h: f64) -> State<N>
where
    P: Plant<N>,
    D: FnMut(f64) -> SVector<f64, N>,
{
    plant.rk4(x, tau, tau_d, t, h)
}

/// The RK4 stages. `accel(δθ, θ, θ̇, τ_d)` is called at `θ = x.θ + δθ` for the four stages, so a
/// plant can reuse what it computed at `x.θ`.
#[inline]
pub fn rk4_stages<const N: usize, D, F>(x: &State<N>, tau_d: &mut D, t: f64, h: f64, mut accel: F) -> State<N>
where
    D: FnMut(f64) -> SVector<f64, N>,
    F: FnMut(&SVector<f64, N>, &SVector<f64, N>, &SVector<f64, N>, &SVector<f64, N>) -> SVector<f64, N>,
{
    let d = rk4_disturbance(tau_d, t, h);
    let (theta, theta_dot) = rk4_tableau(x.theta, x.theta_dot, h, SVector::zeros(), |i, delta, theta_dot| {
        accel(&delta, &(x.theta + delta), &theta_dot, &d[i])
    });
    State { theta, theta_dot }
}

/// The disturbance at the four stage times `t, t + h/2, t + h/2, t + h` (three calls).
#[inline(always)]
fn rk4_disturbance<V: Copy, D: FnMut(f64) -> V>(tau_d: &mut D, t: f64, h: f64) -> [V; 4] {
    let d0 = tau_d(t);
    let d_mid = tau_d(t + 0.5 * h);
    let d1 = tau_d(t + h);
    [d0, d_mid, d_mid, d1]
}

/// The classical RK4 tableau, once for every state type (a joint vector, or joints of several
/// runs in lanes): `stage(i, δθ, θ̇)` is the acceleration of stage `i` at `θ + δθ` and `θ̇`.
/// Returns the new `(θ, θ̇)`.
#[inline(always)]
fn rk4_tableau<V, F>(theta: V, theta_dot: V, h: f64, zero: V, mut stage: F) -> (V, V)
where
    V: Copy + core::ops::Add<Output = V> + core::ops::Mul<f64, Output = V>,
    F: FnMut(usize, V, V) -> V,
{
    let k1v = theta_dot;
    let k1a = stage(0, zero, theta_dot);
    let k2v = theta_dot + k1a * (0.5 * h);
    let k2a = stage(1, k1v * (0.5 * h), k2v);
    let k3v = theta_dot + k2a * (0.5 * h);
    let k3a = stage(2, k2v * (0.5 * h), k3v);
    let k4v = theta_dot + k3a * h;
    let k4a = stage(3, k3v * h, k4v);
    (
        theta + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0),
        theta_dot + (k1a + k2a * 2.0 + k3a * 2.0 + k4a) * (h / 6.0),
    )
}

/// How [`sin_cos_shifted`] gets `sin δ` and `cos δ − 1` for a shift `δ`.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Shift {
    /// `δ = 0` (RK4's first stage): nothing to add.
    Zero,
    /// Two terms of the Taylor series, for |δ| ≤ 1e-3 rad (5 rad/s at the scenarios' 0.2 ms substep).
    Two,
    /// Three terms, for |δ| ≤ 1e-2 rad (50 rad/s).
    Three,
    /// A fresh `sin_cos(θ + δ)`.
    Exact,
}

impl Shift {
    /// The largest |δ| of two terms and of three: the series stop where the first dropped term
    /// is below 1e-17.
    const TWO_MAX: f64 = 1e-3;
    const THREE_MAX: f64 = 1e-2;

    /// Which series `δ` takes.
    #[inline(always)]
    fn of(delta: f64) -> Self {
        if delta == 0.0 {
            Self::Zero
        } else if delta.abs() <= Self::TWO_MAX {
            Self::Two
        } else if delta.abs() <= Self::THREE_MAX {
            Self::Three
        } else {
            Self::Exact
        }
    }
}

/// `(sin(θ + δ), cos(θ + δ))` from `(sin θ, cos θ)`, lane by lane: angle addition with short
/// Taylor series for a small `δ` (see [`Shift`]), a fresh `sin_cos` otherwise.
#[inline(always)]
#[allow(clippy::needless_bitwise_bool)] // the lane tests are meant to run without branches
fn sin_cos_shifted<const L: usize>(theta: Lanes<L>, sin: Lanes<L>, cos: Lanes<L>, delta: Lanes<L>) -> (Lanes<L>, Lanes<L>) {
    // The reciprocals are constants, so no division is left on the stage's critical path.
    #[inline(always)]
    fn two<const L: usize>(delta: Lanes<L>, d2: Lanes<L>) -> (Lanes<L>, Lanes<L>) {
        (delta * (1.0 - d2 * (1.0 / 6.0)), -d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0)))
    }
    #[inline(always)]
    fn three<const L: usize>(delta: Lanes<L>, d2: Lanes<L>) -> (Lanes<L>, Lanes<L>) {
        (
            delta * (1.0 - d2 * (1.0 / 6.0) * (1.0 - d2 * (1.0 / 20.0))),
            -d2 * 0.5 * (1.0 - d2 * (1.0 / 12.0) * (1.0 - d2 * (1.0 / 30.0))),
        )
    }
    // `Shift::of` of every lane at once, with non-short-circuit `&`/`|` so the tests become SIMD
    // compares rather than branches (a NaN δ is beyond both bounds: `Exact`, as there).
    let (mut three_somewhere, mut three_everywhere, mut fix) = (false, true, false);
    for d in delta.0 {
        let nan = d.is_nan();
        let beyond_two = (d.abs() > Shift::TWO_MAX) | nan;
        let beyond_three = (d.abs() > Shift::THREE_MAX) | nan;
        three_somewhere |= beyond_two & !beyond_three;
        three_everywhere &= beyond_two & !beyond_three;
        fix |= (d == 0.0) | beyond_three;
    }
    let d2 = delta * delta;
    // Series of one kind for every lane (always so for one run); else both, picked lane by lane.
    let (sin_d, cos_d_m1) = if !three_somewhere {
        two(delta, d2)
    } else if three_everywhere {
        three(delta, d2)
    } else {
        let (mut a, b) = (two(delta, d2), three(delta, d2));
        for l in 0..L {
            if Shift::of(delta.0[l]) == Shift::Three {
                (a.0 .0[l], a.1 .0[l]) = (b.0 .0[l], b.1 .0[l]);
            }
        }
        a
    };
    // cos δ − 1 is kept apart so the sums do not lose the small terms.
    let mut s = sin + (sin * cos_d_m1 + cos * sin_d);
    let mut c = cos + (cos * cos_d_m1 - sin * sin_d);
    if fix {
        for l in 0..L {
            match Shift::of(delta.0[l]) {
                Shift::Zero => (s.0[l], c.0[l]) = (sin.0[l], cos.0[l]),
                Shift::Exact => (s.0[l], c.0[l]) = (theta.0[l] + delta.0[l]).sin_cos(),
                Shift::Two | Shift::Three => {}
            }
        }
    }
    (s, c)
}

/// Checks a physical parameter is strictly positive and inside the parameter envelope (a
/// denormal mass or length would make `M(θ)` singular in floating point).
fn positive(name: &'static str, v: f64) -> Result<f64> {
    check_positive(name, None, v)
}

/// Checks a physical parameter is non-negative and at most `PARAM_MAX`.
fn non_negative(name: &'static str, v: f64) -> Result<f64> {
    check_non_negative(name, None, v)
}

/// Parameters of the 2-DOF arm; `Default` is the paper's Table 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoLinkParams {
    /// Link lengths (m).
    pub l1: f64,
    pub l2: f64,
    /// Link masses (kg).
    pub m1: f64,
    pub m2: f64,
    /// Viscous friction coefficients (N·m·s/rad).
    pub a1: f64,
    pub a2: f64,
    /// Gravitational acceleration (m/s²).
    pub g: f64,
}

impl Default for TwoLinkParams {
    fn default() -> Self {
        Self {
            l1: 0.2,
            l2: 0.1,
            m1: 10.0,
            m2: 5.0,
            a1: 50.0,
            a2: 50.0,
            g: 9.81,
        }
    }
}

/// The 2-DOF arm of Appendix C, eq. (25). `Default` has Table 1's parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TwoLink {
    p: TwoLinkParams,
}

impl TwoLink {
    pub fn new(p: TwoLinkParams) -> Result<Self> {
        positive("l1", p.l1)?;
        positive("l2", p.l2)?;
        positive("m1", p.m1)?;
        positive("m2", p.m2)?;
        non_negative("a1", p.a1)?;
        non_negative("a2", p.a2)?;
        non_negative("g", p.g)?;
        Ok(Self { p })
    }

    pub fn params(&self) -> &TwoLinkParams {
        &self.p
    }

    /// The mass matrix `M(θ)` of eq. (25).
    pub fn mass_matrix(&self, theta: &Vector2<f64>) -> Matrix2<f64> {
        let [m11, m12, m22] = Self::mass_matrix_from_trig(&TwoLinkLanes::of([self]), Lanes([theta[1].cos()])).map(|m| m.0[0]);
        Matrix2::new(m11, m12, m12, m22)
    }

    /// `C(θ,θ̇)θ̇ + g(θ) + f(θ̇)` of eq. (25).
    pub fn bias(&self, theta: &Vector2<f64>, theta_dot: &Vector2<f64>) -> Vector2<f64> {
        let (s1, c1) = theta[0].sin_cos();
        let (s2, c2) = theta[1].sin_cos();
        let w = Pair([Lanes([theta_dot[0]]), Lanes([theta_dot[1]])]);
        let b = Self::bias_from_trig(&TwoLinkLanes::of([self]), Lanes([c1]), Lanes([c1 * c2 - s1 * s2]), Lanes([s2]), w);
        Vector2::new(b.0[0].0[0], b.0[1].0[0])
    }

    /// `bias` given `cos θ1`, `cos(θ1+θ2)` and `sin θ2`, so the plant step takes two `sin_cos`.
    #[inline(always)]
    fn bias_from_trig<const L: usize>(p: &TwoLinkLanes<L>, c1: Lanes<L>, c12: Lanes<L>, s2: Lanes<L>, theta_dot: Pair<L>) -> Pair<L> {
        let TwoLinkLanes { l1, l2, m1, m2, a1, a2, g } = *p;
        let [w1, w2] = theta_dot.0;
        let h = m2 * l1 * l2 * s2;
        let coriolis = Pair([-h * w2 * (w2 + 2.0 * w1), h * w1 * w1]);
        let gravity = Pair([m2 * l2 * g * c12 + (m1 + m2) * l1 * g * c1, m2 * l2 * g * c12]);
        let friction = Pair([a1 * w1, a2 * w2]);
        coriolis + gravity + friction
    }

    /// `M(θ)` given `cos θ2`, as `[m11, m12, m22]`.
    #[inline(always)]
    fn mass_matrix_from_trig<const L: usize>(p: &TwoLinkLanes<L>, c2: Lanes<L>) -> [Lanes<L>; 3] {
        let TwoLinkLanes { l1, l2, m1, m2, .. } = *p;
        let m22 = m2 * l2 * l2;
        let m12 = m22 + l1 * l2 * m2 * c2;
        let m11 = m22 + 2.0 * l1 * l2 * m2 * c2 + (m1 + m2) * l1 * l1;
        [m11, m12, m22]
    }

    /// `θ̈` given `sin, cos` of both joint angles.
    #[inline(always)]
    fn acceleration_from_trig<const L: usize>(
        p: &TwoLinkLanes<L>,
        (s1, c1): (Lanes<L>, Lanes<L>),
        (s2, c2): (Lanes<L>, Lanes<L>),
        theta_dot: Pair<L>,
        tau: Pair<L>,
        tau_d: Pair<L>,
    ) -> Pair<L> {
        let [m11, m12, m22] = Self::mass_matrix_from_trig(p, c2);
        let b = Self::bias_from_trig(p, c1, c1 * c2 - s1 * s2, s2, theta_dot);
        let rhs = [tau.0[0] - tau_d.0[0] - b.0[0], tau.0[1] - tau_d.0[1] - b.0[1]];
        // Closed-form 2×2 solve: M is symmetric positive definite (det = m2 l2² l1² (m1 + m2 s2²) > 0).
        let inv_det = 1.0 / (m11 * m22 - m12 * m12);
        Pair([(m22 * rhs[0] - m12 * rhs[1]) * inv_det, (m11 * rhs[1] - m12 * rhs[0]) * inv_det])
    }
}

/// [`TwoLinkParams`] of `L` runs, lane by lane.
#[derive(Clone, Copy)]
struct TwoLinkLanes<const L: usize> {
    l1: Lanes<L>,
    l2: Lanes<L>,
    m1: Lanes<L>,
    m2: Lanes<L>,
    a1: Lanes<L>,
    a2: Lanes<L>,
    g: Lanes<L>,
}

impl<const L: usize> TwoLinkLanes<L> {
    #[inline(always)]
    fn of(plants: [&TwoLink; L]) -> Self {
        let lane = |f: fn(&TwoLinkParams) -> f64| Lanes::from_fn(|l| f(&plants[l].p));
        Self {
            l1: lane(|p| p.l1),
            l2: lane(|p| p.l2),
            m1: lane(|p| p.m1),
            m2: lane(|p| p.m2),
            a1: lane(|p| p.a1),
            a2: lane(|p| p.a2),
            g: lane(|p| p.g),
        }
    }
}

/// Joint `i` of lane `l` of a pair is `f(l)[i]`.
#[inline(always)]
fn pair<const L: usize>(mut f: impl FnMut(usize) -> Vector2<f64>) -> Pair<L> {
    let mut p = Pair([Lanes::splat(0.0); 2]);
    for l in 0..L {
        let v = f(l);
        (p.0[0].0[l], p.0[1].0[l]) = (v[0], v[1]);
    }
    p
}

impl Plant<2> for TwoLink {
    fn acceleration(&self, theta: &Vector2<f64>, theta_dot: &Vector2<f64>, tau: &Vector2<f64>, tau_d: &Vector2<f64>) -> Vector2<f64> {
        let trig = |x: f64| {
            let (s, c) = x.sin_cos();
            (Lanes([s]), Lanes([c]))
        };
        let one = |v: &Vector2<f64>| Pair([Lanes([v[0]]), Lanes([v[1]])]);
        let a = Self::acceleration_from_trig(
            &TwoLinkLanes::of([self]),
            trig(theta[0]),
            trig(theta[1]),
            one(theta_dot),
            one(tau),
            one(tau_d),
        );
        Vector2::new(a.0[0].0[0], a.0[1].0[0])
    }

    /// RK4 with the trigonometry of the stages by angle addition from the step's start: two
    /// `sin_cos` per step instead of eight, most of a 2-DOF step's cost.
    fn rk4<D>(&self, x: &State<2>, tau: &Vector2<f64>, tau_d: &mut D, t: f64, h: f64) -> State<2>
    where
        D: FnMut(f64) -> Vector2<f64>,
    {
        let [x] = Self::advance_lanes([self], &[*x], &[*tau], &mut |_, t| tau_d(t), t, h, 1);
        x
    }

    fn advance<D>(&self, x: &State<2>, tau: &Vector2<f64>, tau_d: &mut D, t: f64, h: f64, substeps: u32) -> State<2>
    where
        D: FnMut(f64) -> Vector2<f64>,
    {
        let [x] = Self::advance_lanes([self], &[*x], &[*tau], &mut |_, t| tau_d(t), t, h, substeps);
        x
    }

    /// The lanes in SIMD registers (structure of arrays), and the substeps of one interval each
    /// starting from the trigonometry the previous one ended with (angle addition again): two
    /// `sin_cos` per interval instead of two per substep. On the instruction set of
    /// [`crate::sim_lanes::simd`].
    fn advance_lanes<const L: usize, D>(
        plants: [&Self; L],
        x: &[State<2>; L],
        tau: &[Vector2<f64>; L],
        tau_d: &mut D,
        t: f64,
        h: f64,
        substeps: u32,
    ) -> [State<2>; L]
    where
        D: FnMut(usize, f64) -> Vector2<f64>,
    {
        Self::advance_lanes_on(crate::sim_lanes::simd(), plants, x, tau, tau_d, t, h, substeps)
    }
}

impl TwoLink {
    /// [`Plant::advance_lanes`] on a chosen instruction set (AVX2 only where the CPU has it;
    /// else the baseline build's): the same numbers on each.
    #[allow(clippy::too_many_arguments)]
    pub fn advance_lanes_on<const L: usize, D>(
        simd: Simd,
        plants: [&Self; L],
        x: &[State<2>; L],
        tau: &[Vector2<f64>; L],
        tau_d: &mut D,
        t: f64,
        h: f64,
        substeps: u32,
    ) -> [State<2>; L]
    where
        D: FnMut(usize, f64) -> Vector2<f64>,
    {
        #[cfg(target_arch = "x86_64")]
        if simd == Simd::Avx2 && crate::sim_lanes::avx2_available() {
            // The one `unsafe` of the crate: a `#[target_feature]` function may only be called
            // where the CPU has the feature, which the line above checked. It compiles the same
            // code as the baseline path (`two_link_advance_lanes`), with AVX2 and without FMA.
            #[allow(unsafe_code)]
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { two_link_advance_lanes_avx2(plants, x, tau, tau_d, t, h, substeps) };
        }
        let _ = simd;
        two_link_advance_lanes(plants, x, tau, tau_d, t, h, substeps)
    }
}

/// [`two_link_advance_lanes`] compiled for AVX2 (no FMA, so no operation is fused).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn two_link_advance_lanes_avx2<const L: usize, D>(
    plants: [&TwoLink; L],
    x: &[State<2>; L],
    tau: &[Vector2<f64>; L],
    tau_d: &mut D,
    t: f64,
    h: f64,
    substeps: u32,
) -> [State<2>; L]
where
    D: FnMut(usize, f64) -> Vector2<f64>,
{
    two_link_advance_lanes(plants, x, tau, tau_d, t, h, substeps)
}

/// The 2-DOF arm's `advance_lanes`, written once for every instruction set: always inlined, so
/// each caller compiles it with its own target features.
#[inline(always)]
fn two_link_advance_lanes<const L: usize, D>(
    plants: [&TwoLink; L],
    x: &[State<2>; L],
    tau: &[Vector2<f64>; L],
    tau_d: &mut D,
    t: f64,
    h: f64,
    substeps: u32,
) -> [State<2>; L]
where
    D: FnMut(usize, f64) -> Vector2<f64>,
{
    let p = TwoLinkLanes::of(plants);
    let tau = pair(|l| tau[l]);
    let mut theta = pair(|l| x[l].theta);
    let mut theta_dot = pair(|l| x[l].theta_dot);
    let sin_cos = |v: Lanes<L>| {
        let (mut s, mut c) = (v, v);
        for l in 0..L {
            (s.0[l], c.0[l]) = v.0[l].sin_cos();
        }
        (s, c)
    };
    let mut trig = [sin_cos(theta.0[0]), sin_cos(theta.0[1])];
    for j in 0..substeps {
        let ts = t + f64::from(j) * h;
        let d = rk4_disturbance(&mut |t| pair(|l| tau_d(l, t)), ts, h);
        let (th, w) = rk4_tableau(
            theta,
            theta_dot,
            h,
            Pair([Lanes::splat(0.0); 2]),
            #[inline(always)]
            |i, delta: Pair<L>, w| {
                // The first stage is at θ itself (δ = 0): sin_cos_shifted would return trig as is.
                let (j1, j2) = if i == 0 {
                    (trig[0], trig[1])
                } else {
                    (
                        sin_cos_shifted(theta.0[0], trig[0].0, trig[0].1, delta.0[0]),
                        sin_cos_shifted(theta.0[1], trig[1].0, trig[1].1, delta.0[1]),
                    )
                };
                TwoLink::acceleration_from_trig(&p, j1, j2, w, tau, d[i])
            },
        );
        // Written out: `array::map` does not always inline.
        trig = [
            sin_cos_shifted(theta.0[0], trig[0].0, trig[0].1, th.0[0] - theta.0[0]),
            sin_cos_shifted(theta.0[1], trig[1].0, trig[1].1, th.0[1] - theta.0[1]),
        ];
        (theta, theta_dot) = (th, w);
    }
    core::array::from_fn(|l| State {
        theta: Vector2::new(theta.0[0].0[l], theta.0[1].0[l]),
        theta_dot: Vector2::new(theta_dot.0[0].0[l], theta_dot.0[1].0[l]),
    })
}

/// Parameters of the joint-1 target; `Default` is docs/model.md §3.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointOneParams {
    /// Inertia (kg·m²).
    pub j: f64,
    /// Viscous friction (N·m·s/rad).
    pub b: f64,
    /// Coulomb friction level (N·m).
    pub fc: f64,
    /// Velocity scale of the smoothed Coulomb friction `Fc·tanh(θ̇/ω_c)` (rad/s).
    pub omega_c: f64,
}

impl Default for JointOneParams {
    fn default() -> Self {
        Self {
            j: 0.1,
            b: 1.0,
            fc: 2.0,
            omega_c: 0.01,
        }
    }
}

/// The virtual joint-1 target of docs/model.md §3: `J θ̈ + b θ̇ + Fc·tanh(θ̇/ω_c) + τ_d = τ`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointOne {
    p: JointOneParams,
}

impl JointOne {
    pub fn new(p: JointOneParams) -> Result<Self> {
        positive("j", p.j)?;
        non_negative("b", p.b)?;
        non_negative("fc", p.fc)?;
        positive("omega_c", p.omega_c)?;
        Ok(Self { p })
    }

    pub fn params(&self) -> &JointOneParams {
        &self.p
    }
}

impl Plant<1> for JointOne {
    fn acceleration(&self, _theta: &Vector1<f64>, theta_dot: &Vector1<f64>, tau: &Vector1<f64>, tau_d: &Vector1<f64>) -> Vector1<f64> {
        let JointOneParams { j, b, fc, omega_c } = self.p;
        let w = theta_dot[0];
        Vector1::new((tau[0] - tau_d[0] - b * w - fc * (w / omega_c).tanh()) / j)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    #[test]
    fn two_link_matches_the_appendix_by_hand() {
        let arm = TwoLink::default();
        let theta = Vector2::new(0.3, -0.7);
        let w = Vector2::new(0.5, -1.2);
        let tau = Vector2::new(10.0, -3.0);
        let d = Vector2::new(1.0, 2.0);
        // Hand expansion of eq. (25) with Table 1.
        let (l1, l2, m1, m2, g) = (0.2, 0.1, 10.0, 5.0, 9.81);
        let c2 = (-0.7_f64).cos();
        let s2 = (-0.7_f64).sin();
        let m11 = m2 * l2 * l2 + 2.0 * l1 * l2 * m2 * c2 + (m1 + m2) * l1 * l1;
        let m12 = m2 * l2 * l2 + l1 * l2 * m2 * c2;
        let m22 = m2 * l2 * l2;
        let c = [-m2 * l1 * l2 * s2 * (-1.2) * (-1.2 + 2.0 * 0.5), m2 * l1 * l2 * s2 * 0.25];
        let gr = [
            m2 * l2 * g * (0.3_f64 - 0.7).cos() + (m1 + m2) * l1 * g * 0.3_f64.cos(),
            m2 * l2 * g * (0.3_f64 - 0.7).cos(),
        ];
        let fr = [50.0 * 0.5, 50.0 * -1.2];
        let rhs = Vector2::new(10.0 - 1.0 - c[0] - gr[0] - fr[0], -3.0 - 2.0 - c[1] - gr[1] - fr[1]);
        let want = Matrix2::new(m11, m12, m12, m22).try_inverse().unwrap() * rhs;
        let got = arm.acceleration(&theta, &w, &tau, &d);
        assert!((got - want).norm() < 1e-9 * want.norm(), "{got} vs {want}");
    }

    #[test]
    fn shifted_sin_cos_matches_libm() {
        let deltas = [-0.08, -0.01, -1.1e-3, -1e-3, -1e-9, 0.0, 3e-7, 2e-4, 9.9e-4, 0.00999, 0.2];
        for &theta in &[-3.0, -0.4, 0.0, 0.7, 2.9, 40.0] {
            let (s, c) = f64::sin_cos(theta);
            let one = |delta: f64| {
                let (gs, gc) = sin_cos_shifted(Lanes([theta]), Lanes([s]), Lanes([c]), Lanes([delta]));
                (gs.0[0], gc.0[0])
            };
            for &delta in &deltas {
                let (gs, gc) = one(delta);
                let (ws, wc) = (theta + delta).sin_cos();
                assert!(
                    (gs - ws).abs() < 4e-16 * (1.0 + theta.abs()) && (gc - wc).abs() < 4e-16 * (1.0 + theta.abs()),
                    "θ={theta} δ={delta}"
                );
            }
            // Lanes of every kind of shift side by side: each lane bit for bit its lone value.
            let (ls, lc) = sin_cos_shifted(Lanes([theta; 11]), Lanes([s; 11]), Lanes([c; 11]), Lanes(deltas));
            for (l, &delta) in deltas.iter().enumerate() {
                let (gs, gc) = one(delta);
                assert_eq!(
                    (ls.0[l].to_bits(), lc.0[l].to_bits()),
                    (gs.to_bits(), gc.to_bits()),
                    "θ={theta} δ={delta}"
                );
            }
        }
    }

    #[test]
    fn two_link_lanes_are_each_their_lone_advance() {
        let arms: Vec<TwoLink> = [0.8, 1.0, 1.3]
            .iter()
            .map(|&f| {
                TwoLink::new(TwoLinkParams {
                    m1: 10.0 * f,
                    a2: 50.0 / f,
                    ..TwoLinkParams::default()
                })
                .unwrap()
            })
            .collect();
        // Slow, fast (beyond the series) and resting joints in one pack.
        let x = [
            State::new(Vector2::new(0.3, -1.2), Vector2::new(2.0, -3.5)),
            State::new(Vector2::new(-2.0, 0.5), Vector2::new(80.0, 0.0)),
            State::new(Vector2::new(0.0, 0.0), Vector2::new(0.0, 7.0)),
        ];
        let tau = [Vector2::new(40.0, -7.0), Vector2::new(-200.0, 3.0), Vector2::new(0.0, 0.0)];
        let d = |l: usize, t: f64| Vector2::new(t * l as f64, 0.5);
        let lanes = TwoLink::advance_lanes([&arms[0], &arms[1], &arms[2]], &x, &tau, &mut |l, t| d(l, t), 1.0, 2e-4, 5);
        for l in 0..3 {
            let lone = arms[l].advance(&x[l], &tau[l], &mut |t| d(l, t), 1.0, 2e-4, 5);
            assert_eq!(format!("{:?}", lanes[l]), format!("{lone:?}"), "lane {l}");
        }
    }

    #[test]
    fn two_link_lanes_are_bit_for_bit_the_same_on_both_instruction_sets() {
        use crate::sim_lanes::avx2_available;
        fn pack<const L: usize>(
            simd: Simd,
            arms: &[TwoLink],
            x: &[State<2>],
            tau: &[Vector2<f64>],
            d: &impl Fn(usize, f64) -> Vector2<f64>,
        ) -> Vec<State<2>> {
            let plants: [&TwoLink; L] = core::array::from_fn(|l| &arms[l]);
            let x: [State<2>; L] = core::array::from_fn(|l| x[l]);
            let tau: [Vector2<f64>; L] = core::array::from_fn(|l| tau[l]);
            TwoLink::advance_lanes_on(simd, plants, &x, &tau, &mut |l, t| d(l, t), 1.0, 2e-4, 5).to_vec()
        }
        let arms: Vec<TwoLink> = (0..8)
            .map(|i| {
                let f = 0.8 + 0.07 * f64::from(i);
                TwoLink::new(TwoLinkParams {
                    m1: 10.0 * f,
                    a2: 50.0 / f,
                    ..TwoLinkParams::default()
                })
                .unwrap()
            })
            .collect();
        // Slow, fast (beyond the series) and resting joints.
        let x: Vec<State<2>> = (0..8_usize)
            .map(|i| {
                let f = i as f64;
                State::new(
                    Vector2::new(0.3 - 0.4 * f, 0.5 * f - 1.2),
                    Vector2::new([2.0, 80.0, 0.0, -3.0][i % 4], 7.0 - f),
                )
            })
            .collect();
        let tau: Vec<Vector2<f64>> = (0..8).map(|i| Vector2::new(40.0 - 30.0 * f64::from(i), 3.0)).collect();
        let d = |l: usize, t: f64| Vector2::new(t * l as f64, 0.5);
        let bits = |s: &State<2>| s.theta.iter().chain(s.theta_dot.iter()).map(|v| v.to_bits()).collect::<Vec<_>>();
        // The reference: each run alone on the baseline build.
        let lone: Vec<Vec<u64>> = (0..8)
            .map(|l| bits(&pack::<1>(Simd::Scalar, &arms[l..], &x[l..], &tau[l..], &|_, t| d(l, t))[0]))
            .collect();
        for simd in [Simd::Scalar, Simd::Avx2] {
            for (width, got) in [
                (1, pack::<1>(simd, &arms, &x, &tau, &d)),
                (2, pack::<2>(simd, &arms, &x, &tau, &d)),
                (4, pack::<4>(simd, &arms, &x, &tau, &d)),
                (8, pack::<8>(simd, &arms, &x, &tau, &d)),
            ] {
                for (l, s) in got.iter().enumerate() {
                    assert_eq!(bits(s), lone[l], "{simd:?}, {width} lanes, lane {l}");
                }
            }
        }
        // On this machine the AVX2 path was the one tested (CI's machines have AVX2 too).
        eprintln!("AVX2 available: {}", avx2_available());
    }

    #[test]
    fn two_link_rk4_override_is_the_generic_rk4_step() {
        let arm = TwoLink::default();
        let x = State::new(Vector2::new(0.3, -1.2), Vector2::new(2.0, -3.5));
        let tau = Vector2::new(40.0, -7.0);
        for h in [2e-4, 1e-2, 0.1] {
            let fast = arm.rk4(&x, &tau, &mut |t| Vector2::new(t, 0.5), 1.0, h);
            let plain = rk4_stages(&x, &mut |t| Vector2::new(t, 0.5), 1.0, h, |_, th, w, d| {
                arm.acceleration(th, w, &tau, d)
            });
            let diff = (fast.theta - plain.theta).amax().max((fast.theta_dot - plain.theta_dot).amax());
            assert!(diff < 1e-12, "h={h}: {diff}");
        }
        // advance() carries the trigonometry across substeps; it must equal substeps × rk4_stages.
        let mut plain = x;
        for j in 0..5 {
            plain = rk4_stages(
                &plain,
                &mut |t| Vector2::new(t, 0.5),
                1.0 + f64::from(j) * 2e-4,
                2e-4,
                |_, th, w, d| arm.acceleration(th, w, &tau, d),
            );
        }
        let fast = arm.advance(&x, &tau, &mut |t| Vector2::new(t, 0.5), 1.0, 2e-4, 5);
        let diff = (fast.theta - plain.theta).amax().max((fast.theta_dot - plain.theta_dot).amax());
        assert!(diff < 1e-12, "advance: {diff}");
    }

    #[test]
    fn joint_one_balances_friction_and_torque() {
        let p = JointOne::default();
        // At rest with τ = 0 nothing moves; with θ̇ = 1 rad/s, τ = b + Fc·tanh(100) holds speed.
        assert_eq!(
            p.acceleration(&Vector1::new(0.0), &Vector1::new(0.0), &Vector1::new(0.0), &Vector1::new(0.0))[0],
            0.0
        );
        let hold = 1.0 + 2.0 * 100.0_f64.tanh();
        let a = p.acceleration(
            &Vector1::new(3.0),
            &Vector1::new(1.0),
            &Vector1::new(hold + 0.5),
            &Vector1::new(0.5),
        );
        assert!(a[0].abs() < 1e-12);
        let a = p.acceleration(&Vector1::new(0.0), &Vector1::new(0.0), &Vector1::new(1.0), &Vector1::new(0.0));
        assert!((a[0] - 10.0).abs() < 1e-12);
    }

    #[test]
    fn rk4_is_fourth_order_on_a_known_solution() {
        // J θ̈ + b θ̇ = τ with Fc = 0: θ̇(t) = τ/b (1 − e^{−bt/J}) from rest.
        let p = JointOne::new(JointOneParams {
            fc: 0.0,
            ..JointOneParams::default()
        })
        .unwrap();
        let exact = 2.0 * (1.0 - (-10.0_f64 * 0.1).exp());
        let err = |n: usize| {
            let h = 0.1 / n as f64;
            let mut x = State::new(Vector1::new(0.0), Vector1::new(0.0));
            for k in 0..n {
                x = rk4_step(&p, &x, &Vector1::new(2.0), &mut |_| Vector1::new(0.0), k as f64 * h, h);
            }
            (x.theta_dot[0] - exact).abs()
        };
        let ratio = err(10) / err(20);
        assert!(ratio > 14.0 && ratio < 18.0, "halving h should cut the error ~16×, got {ratio}");
    }

    #[test]
    fn bad_plant_parameters_are_named() {
        let e = TwoLink::new(TwoLinkParams {
            m2: -1.0,
            ..TwoLinkParams::default()
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "parameter `m2` = -1: must be finite and > 0");
        let e = JointOne::new(JointOneParams {
            b: f64::NAN,
            ..JointOneParams::default()
        })
        .unwrap_err();
        assert!(e.to_string().contains("`b` = NaN"));
    }
}

//! The n-link flexible-joint arm of Spong (1987) in a vertical plane:
//!
//! ```text
//! M(q) q̈ + C(q,q̇) q̇ + g(q) + K (q − θ) = w_u        (links, unmatched)
//! J θ̈ − K (q − θ)                     = τ + w_m     (rotors, matched)
//! ```
//!
//! q ∈ Rⁿ link angles (relative joint angles; q = 0 stretches the arm horizontally along
//! +x, gravity along −y), θ ∈ Rⁿ motor angles behind the gear, K = diag(kᵢ) joint
//! stiffnesses, J = diag(Jᵢ) rotor inertias, τ ∈ Rⁿ motor torques. State
//! x = (q, q̇, θ, θ̇) ∈ R^{4n}:
//!
//! ```text
//! f = (q̇, M⁻¹(−C q̇ − g − K(q − θ)), θ̇, J⁻¹K(q − θ)),   B = (0, 0, 0, J⁻¹),   B⊥ = (0, M(q)⁻¹, 0, 0)
//! ```
//!
//! so Bᵀ B⊥ = 0 for all q and the system is already in the form of docs/method.md §1 with M = P = n
//! (B⊥ depends on the state through M(q)). M(q), C(q,q̇)q̇ and g(q) come from the
//! recursive Newton–Euler algorithm for a planar serial chain, allocation-free.
//!
//! ## Dimensions: why two const parameters
//!
//! The state has 4n components, but stable Rust cannot write `SVector<T, {4 * N}>` for a
//! generic `N` (that needs `generic_const_exprs`). [`FlexibleArm`] therefore takes the
//! link count `N` and the state dimension `S` as separate const parameters, and an
//! associated constant asserts S = 4N at compile time (a wrong pair fails to compile
//! where it is used, with the message of the assertion). This keeps the plant generic in
//! n with a single implementation; [`FlexibleArm2`] is the shipped n = 2 instance. Writing
//! n = 2 concretely would be simpler to read but would duplicate the model for every n.

use ismh::{lit, AffineSystem, Error, Result, Scalar};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::flexible_joint::JOINT_STATE_NAMES;

/// Serde for `[T; N]` with a const-generic `N` (serde's own array impls stop at fixed
/// sizes): written as a sequence, read back with a length check.
pub mod serde_array {
    use serde::de::Error as _;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Writes the array as a sequence.
    ///
    /// # Errors
    /// The serializer's.
    pub fn serialize<S, T, const N: usize>(value: &[T; N], serializer: S) -> Result<S::Ok, S::Error>
    where
        S: Serializer,
        T: Serialize,
    {
        serializer.collect_seq(value.iter())
    }

    /// Reads a sequence of exactly N elements.
    ///
    /// # Errors
    /// The deserializer's, or a length other than N.
    pub fn deserialize<'de, D, T, const N: usize>(deserializer: D) -> Result<[T; N], D::Error>
    where
        D: Deserializer<'de>,
        T: Deserialize<'de>,
    {
        let items = Vec::<T>::deserialize(deserializer)?;
        let found = items.len();
        items
            .try_into()
            .map_err(|_| D::Error::invalid_length(found, &format!("{N} elements").as_str()))
    }
}

/// One link with its joint and motor (SI units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmLink<T> {
    /// Link mass mᵢ (kg).
    pub mass: T,
    /// Link length aᵢ, joint i to joint i+1 (m).
    pub length: T,
    /// Distance cᵢ from joint i to the link's centre of mass (m).
    pub com: T,
    /// Link inertia Iᵢ about its centre of mass (kg·m²).
    pub inertia: T,
    /// Joint stiffness kᵢ (N·m/rad).
    pub stiffness: T,
    /// Rotor inertia Jᵢ reflected through the gear (kg·m²).
    pub rotor_inertia: T,
}

impl<T: Scalar> ArmLink<T> {
    /// A uniform rod of mass `mass` and length `length` (c = a/2, I = m a²/12) with joint
    /// stiffness `stiffness` and rotor inertia `rotor_inertia`.
    pub fn uniform(mass: T, length: T, stiffness: T, rotor_inertia: T) -> Self {
        ArmLink {
            mass,
            length,
            com: length * lit::<T>(0.5),
            inertia: mass * length * length / lit::<T>(12.0),
            stiffness,
            rotor_inertia,
        }
    }
}

/// The n-link flexible-joint arm with `N` links and state dimension `S` = 4N (module
/// docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(
    deny_unknown_fields,
    bound(serialize = "T: Serialize", deserialize = "T: Deserialize<'de>")
)]
pub struct FlexibleArm<T, const N: usize, const S: usize> {
    /// The links, from the base outwards.
    #[serde(with = "serde_array")]
    pub links: [ArmLink<T>; N],
    /// Gravity g (m/s²), along −y.
    pub gravity: T,
}

/// The shipped two-link arm: 8 states, 2 motor torques, 2 link disturbances.
pub type FlexibleArm2<T> = FlexibleArm<T, 2, 8>;

/// The four blocks (q, q̇, θ, θ̇) of the state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmState<T: Scalar, const N: usize> {
    /// Link angles q.
    pub q: SVector<T, N>,
    /// Link velocities q̇.
    pub q_dot: SVector<T, N>,
    /// Motor angles θ.
    pub theta: SVector<T, N>,
    /// Motor velocities θ̇.
    pub theta_dot: SVector<T, N>,
}

impl<T: Scalar, const N: usize, const S: usize> FlexibleArm<T, N, S> {
    /// Compile-time check that the state dimension is 4N.
    const DIMENSIONS: () = assert!(S == 4 * N, "FlexibleArm<T, N, S> needs S = 4 * N");

    /// An arm with validated parameters.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the link and the parameter
    /// (`plant.links[1].stiffness`, …).
    pub fn new(links: [ArmLink<T>; N], gravity: T) -> Result<Self> {
        let arm = FlexibleArm { links, gravity };
        arm.validate("plant")?;
        Ok(arm)
    }

    /// Checks masses, lengths, stiffnesses and rotor inertias finite and > 0, centre of
    /// mass distances, link inertias and g finite and ≥ 0; `prefix` names the owner.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the parameter.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        use ismh::error::{require_non_negative, require_positive};
        let () = Self::DIMENSIONS;
        let f = ismh::to_f64::<T>;
        if N == 0 {
            return Err(Error::Config(format!(
                "{prefix}.links: give at least one link"
            )));
        }
        for (i, l) in self.links.iter().enumerate() {
            let name = |p: &str| format!("{prefix}.links[{i}].{p}");
            require_positive(&name("mass"), f(l.mass))?;
            require_positive(&name("length"), f(l.length))?;
            require_non_negative(&name("com"), f(l.com))?;
            require_non_negative(&name("inertia"), f(l.inertia))?;
            require_positive(&name("stiffness"), f(l.stiffness))?;
            require_positive(&name("rotor_inertia"), f(l.rotor_inertia))?;
        }
        require_non_negative(&format!("{prefix}.gravity"), f(self.gravity))
    }

    /// The blocks of a state vector.
    #[inline]
    pub fn blocks(x: &SVector<T, S>) -> ArmState<T, N> {
        let () = Self::DIMENSIONS;
        ArmState {
            q: x.fixed_rows::<N>(0).into_owned(),
            q_dot: x.fixed_rows::<N>(N).into_owned(),
            theta: x.fixed_rows::<N>(2 * N).into_owned(),
            theta_dot: x.fixed_rows::<N>(3 * N).into_owned(),
        }
    }

    /// The state vector of four blocks.
    #[inline]
    pub fn state(blocks: &ArmState<T, N>) -> SVector<T, S> {
        let () = Self::DIMENSIONS;
        let mut x = SVector::<T, S>::zeros();
        x.fixed_rows_mut::<N>(0).copy_from(&blocks.q);
        x.fixed_rows_mut::<N>(N).copy_from(&blocks.q_dot);
        x.fixed_rows_mut::<N>(2 * N).copy_from(&blocks.theta);
        x.fixed_rows_mut::<N>(3 * N).copy_from(&blocks.theta_dot);
        x
    }

    /// K = diag(kᵢ).
    pub fn stiffness_matrix(&self) -> SMatrix<T, N, N> {
        self.diagonal(|link| link.stiffness)
    }

    /// J = diag(Jᵢ).
    pub fn rotor_inertia_matrix(&self) -> SMatrix<T, N, N> {
        self.diagonal(|link| link.rotor_inertia)
    }

    /// diag(f(link₁), …, f(linkₙ)).
    fn diagonal(&self, f: impl Fn(&ArmLink<T>) -> T) -> SMatrix<T, N, N> {
        SMatrix::from_diagonal(&SVector::from_fn(|i, _| f(&self.links[i])))
    }

    /// Recursive Newton–Euler for the planar chain: the joint torques
    /// M(q)q̈ + C(q,q̇)q̇ + g(q), with gravity `gravity` (the base is given the upward
    /// acceleration g, which is equivalent to gravity along −y).
    pub fn inverse_dynamics(
        &self,
        q: &SVector<T, N>,
        q_dot: &SVector<T, N>,
        q_ddot: &SVector<T, N>,
        gravity: T,
    ) -> SVector<T, N> {
        let zero = T::zero();
        let mut cos = [zero; N];
        let mut sin = [zero; N];
        let mut alpha = [zero; N];
        let mut acc_com = [(zero, zero); N];
        let (mut phi, mut w, mut al) = (zero, zero, zero);
        let (mut ax, mut ay) = (zero, gravity);
        for i in 0..N {
            phi += q[i];
            w += q_dot[i];
            al += q_ddot[i];
            let (s, c) = phi.sin_cos();
            // α n − ω² u with u = (c, s), n = (−s, c).
            let tx = -al * s - w * w * c;
            let ty = al * c - w * w * s;
            let link = &self.links[i];
            acc_com[i] = (ax + link.com * tx, ay + link.com * ty);
            ax += link.length * tx;
            ay += link.length * ty;
            cos[i] = c;
            sin[i] = s;
            alpha[i] = al;
        }
        let mut tau = SVector::<T, N>::zeros();
        let (mut fx, mut fy, mut moment) = (zero, zero, zero);
        for i in (0..N).rev() {
            let link = &self.links[i];
            let (c, s) = (cos[i], sin[i]);
            let (mx, my) = (link.mass * acc_com[i].0, link.mass * acc_com[i].1);
            // n_i = n_{i+1} + (a u) × f_{i+1} + (c u) × (m a_c) + I α.
            moment = moment
                + link.length * (c * fy - s * fx)
                + link.com * (c * my - s * mx)
                + link.inertia * alpha[i];
            fx += mx;
            fy += my;
            tau[i] = moment;
        }
        tau
    }

    /// The link mass matrix M(q) (symmetric positive definite), one Newton–Euler pass per
    /// column.
    pub fn mass_matrix(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        let mut m = SMatrix::<T, N, N>::zeros();
        let zero = SVector::<T, N>::zeros();
        for j in 0..N {
            let mut e = SVector::<T, N>::zeros();
            e[j] = T::one();
            m.set_column(j, &self.inverse_dynamics(q, &zero, &e, T::zero()));
        }
        (m + m.transpose()) * lit::<T>(0.5)
    }

    /// C(q,q̇)q̇ + g(q).
    pub fn bias(&self, q: &SVector<T, N>, q_dot: &SVector<T, N>) -> SVector<T, N> {
        self.inverse_dynamics(q, q_dot, &SVector::zeros(), self.gravity)
    }

    /// The gravity torques g(q).
    pub fn gravity_torque(&self, q: &SVector<T, N>) -> SVector<T, N> {
        self.inverse_dynamics(q, &SVector::zeros(), &SVector::zeros(), self.gravity)
    }

    /// The equilibrium holding the links at q*: θ* = q* + K⁻¹g(q*), motor torques
    /// τ* = g(q*); returns (x*, τ*).
    pub fn equilibrium(&self, q_star: &SVector<T, N>) -> (SVector<T, S>, SVector<T, N>) {
        let g = self.gravity_torque(q_star);
        let theta = SVector::<T, N>::from_fn(|i, _| q_star[i] + g[i] / self.links[i].stiffness);
        let x = Self::state(&ArmState {
            q: *q_star,
            q_dot: SVector::zeros(),
            theta,
            theta_dot: SVector::zeros(),
        });
        (x, g)
    }

    /// The total energy, from the kinematics (independently of the Newton–Euler
    /// recursion): link kinetic energy Σ ½mᵢ‖v_cᵢ‖² + ½Iᵢωᵢ², potential Σ mᵢ g y_cᵢ,
    /// spring ½(q − θ)ᵀK(q − θ), rotor ½θ̇ᵀJθ̇. Along the motion
    /// Ė = q̇ᵀw_u + θ̇ᵀ(τ + w_m).
    pub fn energy(&self, x: &SVector<T, S>) -> T {
        let b = Self::blocks(x);
        let half = lit::<T>(0.5);
        let zero = T::zero();
        let (mut phi, mut w) = (zero, zero);
        let (mut vx, mut vy, mut y) = (zero, zero, zero);
        let mut energy = zero;
        for i in 0..N {
            let link = &self.links[i];
            phi += b.q[i];
            w += b.q_dot[i];
            let (s, c) = phi.sin_cos();
            let (vcx, vcy) = (vx - link.com * w * s, vy + link.com * w * c);
            energy += half * link.mass * (vcx * vcx + vcy * vcy) + half * link.inertia * w * w;
            energy += link.mass * self.gravity * (y + link.com * s);
            vx -= link.length * w * s;
            vy += link.length * w * c;
            y += link.length * s;
            let stretch = b.q[i] - b.theta[i];
            energy += half * link.stiffness * stretch * stretch
                + half * link.rotor_inertia * b.theta_dot[i] * b.theta_dot[i];
        }
        energy
    }

    /// M(q)⁻¹ by Cholesky; NaN when M is not positive definite (impossible for valid
    /// parameters), so that a simulation stops with a non-finite-state error.
    #[inline]
    fn inverse_mass(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        match self.mass_matrix(q).cholesky() {
            Some(c) => c.inverse(),
            None => SMatrix::repeat(lit::<T>(f64::NAN)),
        }
    }
}

impl<T: Scalar> FlexibleArm2<T> {
    /// A two-link arm of equal uniform links: 1 kg, 0.5 m, joint stiffness 100 N·m/rad,
    /// rotor inertia 0.05 kg·m² (the FJR of docs/method.md §4 has k = 100, J = 0.02), g = 9.81.
    pub fn default_two_link() -> Self {
        let link = ArmLink::uniform(lit(1.0), lit(0.5), lit(100.0), lit(0.05));
        FlexibleArm {
            links: [link, link],
            gravity: lit(9.81),
        }
    }
}

impl<T: Scalar, const N: usize, const S: usize> AffineSystem<T, S, N, N> for FlexibleArm<T, N, S> {
    #[inline]
    fn drift(&self, x: &SVector<T, S>, _t: T) -> SVector<T, S> {
        let b = Self::blocks(x);
        let spring =
            (b.q - b.theta).component_mul(&SVector::from_fn(|i, _| self.links[i].stiffness));
        let link_acc = self.inverse_mass(&b.q) * (-self.bias(&b.q, &b.q_dot) - spring);
        let rotor_acc = SVector::<T, N>::from_fn(|i, _| spring[i] / self.links[i].rotor_inertia);
        Self::state(&ArmState {
            q: b.q_dot,
            q_dot: link_acc,
            theta: b.theta_dot,
            theta_dot: rotor_acc,
        })
    }

    #[inline]
    fn input_matrix(&self, _x: &SVector<T, S>, _t: T) -> SMatrix<T, S, N> {
        let () = Self::DIMENSIONS;
        let mut b = SMatrix::<T, S, N>::zeros();
        for i in 0..N {
            b[(3 * N + i, i)] = T::one() / self.links[i].rotor_inertia;
        }
        b
    }

    #[inline]
    fn unmatched_matrix(&self, x: &SVector<T, S>, _t: T) -> SMatrix<T, S, N> {
        let q = x.fixed_rows::<N>(0).into_owned();
        let mut bp = SMatrix::<T, S, N>::zeros();
        bp.fixed_view_mut::<N, N>(N, 0)
            .copy_from(&self.inverse_mass(&q));
        bp
    }

    fn state_name(&self, i: usize) -> String {
        match JOINT_STATE_NAMES.get(i / N.max(1)) {
            Some(name) => format!("{name}_{}", i % N.max(1) + 1),
            None => format!("x{}", i + 1),
        }
    }

    fn input_name(&self, i: usize) -> String {
        format!("tau_{}", i + 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    #[test]
    fn two_link_mass_matrix_matches_the_textbook_closed_form() {
        // Spong–Hutchinson–Vidyasagar §7.4: d11 = m1c1² + m2(a1² + c2² + 2a1c2 cos q2)
        // + I1 + I2, d12 = m2(c2² + a1c2 cos q2) + I2, d22 = m2c2² + I2.
        let arm = FlexibleArm2::<f64>::default_two_link();
        let [l1, l2] = arm.links;
        let q = Vector2::<f64>::new(0.4, -1.1);
        let c2 = q[1].cos();
        let d11 = l1.mass * l1.com.powi(2)
            + l2.mass * (l1.length.powi(2) + l2.com.powi(2) + 2.0 * l1.length * l2.com * c2)
            + l1.inertia
            + l2.inertia;
        let d12 = l2.mass * (l2.com.powi(2) + l1.length * l2.com * c2) + l2.inertia;
        let d22 = l2.mass * l2.com.powi(2) + l2.inertia;
        let m = arm.mass_matrix(&q);
        assert!((m - Matrix2::new(d11, d12, d12, d22)).amax() < 1e-14, "{m}");
        // Gravity: g1 = (m1c1 + m2a1) g cos q1 + m2c2 g cos(q1 + q2), g2 = m2c2 g cos(q1+q2).
        let g = arm.gravity_torque(&q);
        let gr = arm.gravity;
        let g2 = l2.mass * l2.com * gr * (q[0] + q[1]).cos();
        let g1 = (l1.mass * l1.com + l2.mass * l1.length) * gr * q[0].cos() + g2;
        assert!((g - Vector2::new(g1, g2)).amax() < 1e-13);
    }

    #[test]
    fn channels_are_orthogonal_and_equilibrium_is_at_rest() {
        let arm = FlexibleArm2::<f64>::default_two_link();
        let (x, tau) = arm.equilibrium(&Vector2::new(0.3, 0.5));
        let xd = arm.dynamics(
            &x,
            0.0,
            &tau,
            &SVector::zeros(),
            &SVector::<f64, 2>::zeros(),
        );
        assert!(xd.amax() < 1e-12, "{xd}");
        assert!(ismh::channel_coupling(&arm, &x, 0.0) == 0.0);
        assert_eq!(AffineSystem::<f64, 8, 2, 2>::state_name(&arm, 5), "theta_2");
        let bad = FlexibleArm2 {
            links: [
                ArmLink {
                    stiffness: -1.0,
                    ..arm.links[0]
                },
                arm.links[1],
            ],
            ..arm
        };
        let e = bad.validate("plant").unwrap_err().to_string();
        assert!(e.contains("plant.links[0].stiffness"), "{e}");
    }
}

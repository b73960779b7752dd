//! The cart–pole (inverted pendulum on a cart), declared by its physical channels and
//! turned into the system class of docs/method.md §1 by [`ismh::SplitChannels`].
//!
//! State x = (p, θ, ṗ, θ̇): cart position p, pole angle θ from the upright (positive
//! towards +p). Input F: the force on the cart; matched disturbance d: a force on the
//! cart (it acts exactly like F); physical disturbance τ_d: a torque on the pole. With
//! the cart mass M_c, the pole mass m, the pivot–centre-of-mass distance l, the pole's
//! inertia I about its centre of mass and gravity g, Lagrange's equations give
//!
//! ```text
//! [ M_c + m     m l cos θ ] [ p̈ ]   [ m l sin θ θ̇² ]   [ F + d ]
//! [ m l cos θ   I + m l²  ] [ θ̈ ] = [ m g l sin θ   ] + [ τ_d   ]
//! ```
//!
//! so with 𝐌(θ) the mass matrix and h the right-hand vector,
//!
//! ```text
//! f = (ṗ, θ̇, 𝐌⁻¹h),   B(x) = (0, 0, 𝐌⁻¹e1),   E(x) = (0, 0, 𝐌⁻¹e2)
//! ```
//!
//! Both B and E depend on θ, and E is not orthogonal to B (𝐌⁻¹ is not diagonal): the
//! pole torque has a matched part L_m(θ) τ_d, which [`ismh::SplitChannels`] separates.
//! [`CartPoleSystem`] is the resulting [`ismh::AffineSystem`] (N = 4, M = 1, P = 1, with
//! w_u = τ_d). The upright x = 0, F = 0 is an (unstable) equilibrium.

use ismh::{lit, Linearizable, PhysicalPlant, Result, Scalar, SplitChannels};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector4};
use serde::{Deserialize, Serialize};

/// The cart–pole as an [`ismh::AffineSystem`]: the physical plant with split channels.
pub type CartPoleSystem<T> = SplitChannels<CartPole<T>>;

/// Physical constants of the cart–pole (SI units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartPoleParameters<T> {
    /// Cart mass M_c (kg).
    pub cart_mass: T,
    /// Pole mass m (kg).
    pub pole_mass: T,
    /// Distance l from the pivot to the pole's centre of mass (m).
    pub pole_com: T,
    /// Pole inertia I about its centre of mass (kg·m²).
    pub pole_inertia: T,
    /// Gravity g (m/s²).
    pub gravity: T,
}

impl<T: Scalar> CartPoleParameters<T> {
    /// The classic benchmark values (Barto, Sutton and Anderson 1983): M_c = 1 kg,
    /// m = 0.1 kg, a uniform pole of length 1 m (l = 0.5 m, I = m(2l)²/12 = m l²/3),
    /// g = 9.81 m/s².
    pub fn classic() -> Self {
        let (m, l) = (0.1, 0.5);
        CartPoleParameters {
            cart_mass: lit(1.0),
            pole_mass: lit(m),
            pole_com: lit(l),
            pole_inertia: lit(m * l * l / 3.0),
            gravity: lit(9.81),
        }
    }

    /// Checks masses and l finite and > 0, I and g finite and ≥ 0; `prefix` names the
    /// owner in messages (e.g. `plant` gives `plant.pole_mass`).
    ///
    /// # Errors
    /// [`ismh::Error::InvalidParameter`] naming the parameter and its range.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        use ismh::error::{require_non_negative, require_positive};
        let f = ismh::to_f64::<T>;
        require_positive(&format!("{prefix}.cart_mass"), f(self.cart_mass))?;
        require_positive(&format!("{prefix}.pole_mass"), f(self.pole_mass))?;
        require_positive(&format!("{prefix}.pole_com"), f(self.pole_com))?;
        require_non_negative(&format!("{prefix}.pole_inertia"), f(self.pole_inertia))?;
        require_non_negative(&format!("{prefix}.gravity"), f(self.gravity))
    }
}

impl<T: Scalar> Default for CartPoleParameters<T> {
    fn default() -> Self {
        Self::classic()
    }
}

/// The physical cart–pole plant (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct CartPole<T> {
    /// Physical constants.
    pub params: CartPoleParameters<T>,
}

impl<T: Scalar> CartPole<T> {
    /// A plant with validated parameters.
    ///
    /// # Errors
    /// [`ismh::Error::InvalidParameter`] for an invalid constant.
    pub fn new(params: CartPoleParameters<T>) -> Result<Self> {
        params.validate("plant")?;
        Ok(CartPole { params })
    }

    /// The classic benchmark plant ([`CartPoleParameters::classic`]).
    pub fn classic() -> Self {
        CartPole {
            params: CartPoleParameters::classic(),
        }
    }

    /// The plant as an [`ismh::AffineSystem`] with split channels.
    pub fn system(self) -> CartPoleSystem<T> {
        SplitChannels::new(self)
    }

    /// The mass matrix 𝐌(θ).
    #[inline]
    pub fn mass_matrix(&self, theta: T) -> Matrix2<T> {
        let CartPoleParameters {
            cart_mass,
            pole_mass,
            pole_com,
            pole_inertia,
            ..
        } = self.params;
        let coupling = pole_mass * pole_com * theta.cos();
        Matrix2::new(
            cart_mass + pole_mass,
            coupling,
            coupling,
            pole_inertia + pole_mass * pole_com * pole_com,
        )
    }

    /// 𝐌(θ)⁻¹ in closed form (det 𝐌 = (M_c + m)(I + m l²) − m²l²cos²θ > 0).
    #[inline]
    pub fn inverse_mass_matrix(&self, theta: T) -> Matrix2<T> {
        let m = self.mass_matrix(theta);
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        Matrix2::new(m[(1, 1)], -m[(0, 1)], -m[(1, 0)], m[(0, 0)]) / det
    }

    /// The vector h(θ, θ̇) = (m l sin θ θ̇², m g l sin θ) of the module docs.
    #[inline]
    fn bias(&self, theta: T, theta_dot: T) -> Vector2<T> {
        let p = &self.params;
        let mls = p.pole_mass * p.pole_com * theta.sin();
        Vector2::new(mls * theta_dot * theta_dot, mls * p.gravity)
    }

    /// The total energy ½ q̇ᵀ𝐌(θ)q̇ + m g l cos θ; along the motion
    /// Ė = ṗ (F + d) + θ̇ τ_d.
    pub fn energy(&self, x: &SVector<T, 4>) -> T {
        let qd = Vector2::new(x[2], x[3]);
        let p = &self.params;
        qd.dot(&(self.mass_matrix(x[1]) * qd)) * lit::<T>(0.5)
            + p.pole_mass * p.gravity * p.pole_com * x[1].cos()
    }
}

impl<T: Scalar> PhysicalPlant<T, 4, 1, 1> for CartPole<T> {
    #[inline]
    fn drift(&self, x: &SVector<T, 4>, _t: T) -> SVector<T, 4> {
        let acc = self.inverse_mass_matrix(x[1]) * self.bias(x[1], x[3]);
        Vector4::new(x[2], x[3], acc[0], acc[1])
    }

    #[inline]
    fn input_matrix(&self, x: &SVector<T, 4>, _t: T) -> SMatrix<T, 4, 1> {
        let inv = self.inverse_mass_matrix(x[1]);
        Vector4::new(T::zero(), T::zero(), inv[(0, 0)], inv[(1, 0)])
    }

    #[inline]
    fn disturbance_matrix(&self, x: &SVector<T, 4>, _t: T) -> SMatrix<T, 4, 1> {
        let inv = self.inverse_mass_matrix(x[1]);
        Vector4::new(T::zero(), T::zero(), inv[(0, 1)], inv[(1, 1)])
    }

    fn state_name(&self, i: usize) -> String {
        ["p", "theta", "p_dot", "theta_dot"]
            .get(i)
            .map_or_else(|| format!("x{}", i + 1), |s| s.to_string())
    }

    fn input_name(&self, _i: usize) -> String {
        "force".into()
    }
}

impl<T: Scalar> Linearizable<T, 4, 1> for CartPole<T> {
    /// With a = 𝐌⁻¹(h + e1 u): ∂a/∂θ = 𝐌⁻¹(∂h/∂θ − 𝐌′ a), ∂a/∂θ̇ = 𝐌⁻¹ ∂h/∂θ̇,
    /// 𝐌′ = −m l sin θ (e1e2ᵀ + e2e1ᵀ).
    fn state_jacobian(&self, x: &SVector<T, 4>, u: &SVector<T, 1>, _t: T) -> SMatrix<T, 4, 4> {
        let p = &self.params;
        let (theta, theta_dot) = (x[1], x[3]);
        let (s, c) = theta.sin_cos();
        let ml = p.pole_mass * p.pole_com;
        let inv = self.inverse_mass_matrix(theta);
        let acc = inv * (self.bias(theta, theta_dot) + Vector2::new(u[0], T::zero()));
        let dh_dtheta = Vector2::new(ml * c * theta_dot * theta_dot, ml * p.gravity * c);
        let dm_dtheta = Matrix2::new(T::zero(), -ml * s, -ml * s, T::zero());
        let da_dtheta = inv * (dh_dtheta - dm_dtheta * acc);
        let da_dtheta_dot = inv * Vector2::new(lit::<T>(2.0) * ml * s * theta_dot, T::zero());
        let (z, one) = (T::zero(), T::one());
        SMatrix::<T, 4, 4>::new(
            z,
            z,
            one,
            z, //
            z,
            z,
            z,
            one, //
            z,
            da_dtheta[0],
            z,
            da_dtheta_dot[0], //
            z,
            da_dtheta[1],
            z,
            da_dtheta_dot[1],
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ismh::AffineSystem;
    use nalgebra::Vector1;

    #[test]
    fn equations_of_motion_satisfy_lagranges_equations() {
        let plant = CartPole::<f64>::classic();
        let sys = plant.system();
        let x = Vector4::new(0.2, 0.4, -0.3, 1.1);
        let (force, d, tau) = (2.0, 0.5, -0.07);
        let xd = sys.dynamics(
            &x,
            0.0,
            &Vector1::new(force),
            &Vector1::new(d),
            &Vector1::new(tau),
        );
        let p = plant.params;
        let (s, c) = x[1].sin_cos();
        let ml = p.pole_mass * p.pole_com;
        let eq1 = (p.cart_mass + p.pole_mass) * xd[2] + ml * c * xd[3] - ml * s * x[3] * x[3];
        let eq2 = ml * c * xd[2] + (p.pole_inertia + ml * p.pole_com) * xd[3] - ml * p.gravity * s;
        assert!((eq1 - force - d).abs() < 1e-12);
        assert!((eq2 - tau).abs() < 1e-12);
        assert_eq!((xd[0], xd[1]), (x[2], x[3]));
        assert!(ismh::channel_coupling(&sys, &x, 0.0) < 1e-15);
    }

    #[test]
    fn invalid_constants_are_named() {
        let bad = CartPoleParameters {
            pole_com: 0.0,
            ..CartPoleParameters::<f64>::classic()
        };
        let e = CartPole::new(bad).unwrap_err().to_string();
        assert!(e.contains("plant.pole_com"), "{e}");
    }
}

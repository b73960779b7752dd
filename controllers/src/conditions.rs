//! The gain conditions of the two FJR controllers (docs/method.md §2, \[11\], \[63\]).

use ismh::{to_f64, Condition, IntegralSlidingSurface, Result, Scalar};
use ismh_plants::FjrParameters;
use nalgebra::{RowVector4, SVector};

use crate::backstepping::{DerivativeModel, FjrErrorSystem};

/// Which published form accompanies the exact condition.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum PaperForm {
    /// iSMH: Γ > W_m + (‖B⊥‖/‖B‖) W_u \[11\].
    Ism11,
    /// Cao–Xu: ρ > ρ_m + ‖(DB)⁻¹D B⊥‖ ρ_u \[63\]; identical to the exact form here.
    CaoXu63,
}

/// Conditions on a switching gain for the error system, surface D and disturbance
/// bounds W_m, W_u.
pub(crate) fn ism_conditions<T: Scalar>(
    system: &FjrErrorSystem<T>,
    surface: &[T; 4],
    derivatives: DerivativeModel,
    gain: T,
    form: PaperForm,
    w_m: T,
    w_u: T,
) -> Result<Vec<Condition>> {
    let d = RowVector4::from_row_slice(surface);
    let s = IntegralSlidingSurface::new(d);
    let bounds = s.gain_bounds(system, &SVector::zeros(), T::zero(), w_m, w_u)?;
    let (sym, exact_ref) = match form {
        PaperForm::Ism11 => ("Γ", "docs/method.md §2"),
        PaperForm::CaoXu63 => ("ρ", "[63] with ΔB_m = 0"),
    };
    let mut out = vec![Condition {
        id: "gain_exact".into(),
        statement: format!("{sym} > W_m + ‖(DB)⁻¹DB⊥‖∞·W_u ({exact_ref})"),
        required: to_f64(bounds.exact),
        actual: to_f64(gain),
        fix: None,
    }];
    if form == PaperForm::Ism11 {
        out.push(Condition {
            id: "gain_paper_11".into(),
            statement: format!("{sym} > W_m + (‖B⊥‖/‖B‖)·W_u (paper [11])"),
            required: to_f64(bounds.paper),
            actual: to_f64(gain),
            fix: None,
        });
    }
    let rotor_velocity = surface[0] == T::zero()
        && surface[1] == T::zero()
        && surface[2] == T::zero()
        && surface[3] == T::one();
    if derivatives == DerivativeModel::Nominal && rotor_velocity {
        let FjrParameters { m, k, j, g } = system.model;
        let base = k - system.gains.link_p;
        let worst = (base + g).abs().max((base - g).abs());
        let remainder = j * worst / (k * m);
        out.push(Condition {
            id: "gain_nominal_derivatives".into(),
            statement: format!(
                "{sym} > W_m + max|J(k − k_pc + g cos q)/(k m)|·W_u (matched remainder of the \
                 nominal derivative model)"
            ),
            required: to_f64(bounds.exact + remainder * w_u),
            actual: to_f64(gain),
            fix: None,
        });
    }
    Ok(out)
}

//! The FJR H∞ certificate against the numbers of docs/method.md §6
//! (`hinf-certificate.md`), by independent routes where possible: closed-form d_i vs
//! the HJI matrix of the actual error system, sampling + local search vs eigenvalues,
//! closed-form gain vs Hamiltonian iteration vs frequency sweep.

use ismh::hinf::norm::{frequency_sweep, hinf_norm};
use ismh::hinf::verify::{
    max_symmetric_eigenvalue, quadratic_hji_matrix, verify_hji, Region, VerifyOptions,
};
use ismh::{
    AffineSystem, IntegralSlidingSurface, NonlinearHInf, QuadraticStorage, WeightedStateOutput,
};
use ismh_controllers::certificate::{
    closed_form_gain, closed_loop_gain, closed_loop_system, feasible_rho_limit, hji_matrix,
    infimum_gamma_over_rho, smallest_gamma, CertificateTest, FjrCertificate,
};
use ismh_controllers::{DerivativeModel, IsmhFjrParams};
use nalgebra::{Matrix4, RowVector4, SVector, Vector4};

fn sets() -> [(&'static str, IsmhFjrParams<f64>); 2] {
    [
        ("set 1", IsmhFjrParams::paper_sim1()),
        ("set 2", IsmhFjrParams::paper_sim2()),
    ]
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn at(p: &IsmhFjrParams<f64>, gamma: f64, beta2: f64, beta5: f64) -> IsmhFjrParams<f64> {
    IsmhFjrParams {
        gamma,
        beta2,
        beta5,
        ..p.clone()
    }
}

#[test]
fn infimum_of_gamma_over_rho_matches_the_spec_table() {
    let exact = [0.2019951746, 0.2016627773];
    let paper = [0.4079412937, 0.4066237301];
    for (i, (name, p)) in sets().iter().enumerate() {
        let e = infimum_gamma_over_rho(p, CertificateTest::Exact).unwrap();
        let q = infimum_gamma_over_rho(p, CertificateTest::Paper49).unwrap();
        println!(
            "{name}: inf γ/ρ exact {e:.10} (spec {}), [49] {q:.10} (spec {})",
            exact[i], paper[i]
        );
        assert!(rel(e, exact[i]) < 1e-6, "{name}: {e}");
        assert!(rel(q, paper[i]) < 1e-6, "{name}: {q}");
        // The paper's test loses a factor ≈ 2.02.
        assert!((q / e - 2.02).abs() < 0.01, "{name}: ratio {}", q / e);
    }
}

#[test]
fn smallest_gamma_at_unit_weight_matches_the_spec_table() {
    let exact = [0.2020018, 0.2018224];
    let paper = [0.4079413, 0.4066237];
    for (i, (name, p)) in sets().iter().enumerate() {
        let e = smallest_gamma(p, 1.0, CertificateTest::Exact).unwrap();
        let q = smallest_gamma(p, 1.0, CertificateTest::Paper49).unwrap();
        println!(
            "{name}: γ(ρ=1) exact {:.7} (spec {}), β2 {:.6}, β5 {:.6}; [49] {:.7} (spec {}); \
             witness ε {:.3e}",
            e.smallest_gamma,
            exact[i],
            e.beta2,
            e.beta5,
            q.smallest_gamma,
            paper[i],
            e.witness.epsilon
        );
        assert!(rel(e.smallest_gamma, exact[i]) < 1e-4, "{name}: {e:?}");
        assert!(rel(q.smallest_gamma, paper[i]) < 1e-4, "{name}: {q:?}");
        assert!((e.gamma_over_rho - e.smallest_gamma).abs() < 1e-15);
        for (s, test) in [(&e, CertificateTest::Exact), (&q, CertificateTest::Paper49)] {
            assert!(s.witness.passes(test), "{name} {test:?}: {:#?}", s.witness);
            assert!(s.witness.epsilon > 0.0 && s.beta2 > 0.0 && s.beta5 > 0.0);
            assert!(
                s.witness.hji_eigenvalues[3] <= 0.0,
                "{:?}",
                s.witness.hji_eigenvalues
            );
        }
        // Below the infimum nothing is certified (ε → 0 is best; try the witness β's).
        let below = at(p, 0.999 * e.smallest_gamma, e.beta2, e.beta5);
        assert!(
            !FjrCertificate::evaluate(&below, 1.0, 1e-9)
                .unwrap()
                .certified
        );
        // γ scales with ρ: at small ρ, γ/ρ tends to the infimum.
        let small = smallest_gamma(p, 1e-3, CertificateTest::Exact).unwrap();
        let inf = infimum_gamma_over_rho(p, CertificateTest::Exact).unwrap();
        assert!(rel(small.gamma_over_rho, inf) < 1e-6, "{small:?}");
    }
}

#[test]
fn feasible_weight_range_matches_the_spec_table() {
    let limits = [122.91, 25.07];
    for (i, (name, p)) in sets().iter().enumerate() {
        let l = feasible_rho_limit(p, CertificateTest::Exact).unwrap();
        let l49 = feasible_rho_limit(p, CertificateTest::Paper49).unwrap();
        println!(
            "{name}: ρ limit exact {l:.4} (spec < {}), [49] {l49:.4}",
            limits[i]
        );
        assert!(rel(l, limits[i]) < 1e-3, "{name}: {l}");
        assert!(l49 <= l);
        assert!(smallest_gamma(p, 0.99 * l, CertificateTest::Exact).is_ok());
        let err = smallest_gamma(p, 1.01 * l, CertificateTest::Exact).unwrap_err();
        assert!(err.to_string().contains("no γ is certified"), "{err}");
    }
}

#[test]
fn explicit_feasible_point_passes_with_all_eigenvalues_below_minus_0_44() {
    let beta1 = [30.0030, 36.0024];
    let beta3 = [632500.0, 128000.0];
    for (i, (name, p)) in sets().iter().enumerate() {
        let point = at(p, 0.25, 0.6, 0.03);
        let cert = FjrCertificate::evaluate(&point, 1.0, 0.05).unwrap();
        assert!(cert.certified, "{name}: {cert:#?}");
        assert!(
            (cert.beta[0] - beta1[i]).abs() < 5e-5,
            "{name}: β1 {}",
            cert.beta[0]
        );
        assert!(
            (cert.beta[2] - beta3[i]).abs() < 1e-9,
            "{name}: β3 {}",
            cert.beta[2]
        );
        assert!(
            cert.hji_matrix_discrepancy < 1e-14,
            "{}",
            cert.hji_matrix_discrepancy
        );
        // Independent route: M of the actual error system, built here from the core's
        // pieces (g1 from the sliding surface D = (0 0 0 1), P from [42]–[43]).
        let sys = point.error_system();
        let x0 = SVector::<f64, 4>::zeros();
        let surface = IntegralSlidingSurface::new(RowVector4::new(0.0, 0.0, 0.0, 1.0));
        let g1 = surface.reduced_disturbance_matrix(&sys, &x0, 0.0).unwrap();
        let m = quadratic_hji_matrix(
            &sys.system_matrix(),
            &sys.input_matrix(&x0, 0.0),
            &g1,
            &point.storage_matrix(),
            0.25,
            &Matrix4::identity(),
            &(Matrix4::identity() * 0.05),
        )
        .unwrap();
        assert_eq!(m, hji_matrix(&point, 1.0, 0.05).unwrap());
        let lmax = max_symmetric_eigenvalue(&m).unwrap();
        println!(
            "{name}: feasible point λ_max(M) = {lmax:.6}, β1 = {:.4}",
            cert.beta[0]
        );
        assert!(lmax <= -0.44, "{name}: λ_max = {lmax}");
        assert!((lmax - cert.hji_eigenvalues[3]).abs() < 1e-9);
        // Every condition reports its margin.
        for c in cert.positivity.iter().chain(&cert.exact) {
            assert!(c.holds && c.margin >= 0.0, "{c}");
        }
    }
}

#[test]
fn paper_point_meets_49_and_its_rotor_lines_are_vacuous() {
    for (name, p) in sets() {
        let point = at(&p, 0.5, 1.25, 0.1);
        let cert = FjrCertificate::evaluate(&point, 1.0, 0.05).unwrap();
        assert!(cert.certified && cert.paper49_holds, "{name}: {cert:#?}");
        assert!(cert.passes(CertificateTest::Paper49));
        let lines: Vec<_> = cert
            .paper49
            .iter()
            .map(|c| (c.id.as_str(), c.vacuous))
            .collect();
        assert_eq!(
            lines,
            [
                ("k_pc", false),
                ("k_dc", false),
                ("k_pf", true),
                ("k_df", true)
            ],
            "{name}"
        );
        for c in &cert.paper49 {
            println!("{name}: {c}");
        }
        // [49] is sufficient only: the feasible point of the exact test fails it.
        let exact_only = FjrCertificate::evaluate(&at(&p, 0.25, 0.6, 0.03), 1.0, 0.05).unwrap();
        assert!(exact_only.certified && !exact_only.paper49_holds);
    }
}

fn fjr_verification(
    p: &IsmhFjrParams<f64>,
    gamma: f64,
    samples: usize,
) -> ismh::hinf::verify::HjiReport<f64, 4> {
    let point = at(p, gamma, 0.6, 0.03);
    let sys = point.error_system();
    let surface = IntegralSlidingSurface::new(RowVector4::new(0.0, 0.0, 0.0, 1.0));
    let g1 = surface
        .reduced_disturbance_matrix(&sys, &SVector::zeros(), 0.0)
        .unwrap();
    let hinf = NonlinearHInf::new(
        QuadraticStorage::new(point.storage_matrix()).unwrap(),
        gamma,
    )
    .unwrap();
    let perf = WeightedStateOutput {
        output_weight: 1.0,
        epsilon: 0.05,
    };
    let region = Region::symmetric_box(Vector4::repeat(1.0));
    verify_hji(
        &sys,
        &g1,
        &hinf,
        &perf,
        &region,
        (0.0, 0.0),
        &VerifyOptions {
            samples,
            ..VerifyOptions::default()
        },
    )
    .unwrap()
}

#[test]
fn sampling_verifier_confirms_the_feasible_point_on_a_million_samples() {
    let p = IsmhFjrParams::<f64>::paper_sim1();
    let r = fjr_verification(&p, 0.25, 1_000_000);
    let lmax = hji_matrix(&at(&p, 0.25, 0.6, 0.03), 1.0, 0.05)
        .map(|m| max_symmetric_eigenvalue(&m).unwrap())
        .unwrap();
    println!(
        "verifier: max H = {:.3e}, max H/‖x‖² = {:.6} (λ_max {lmax:.6}), {} evaluations",
        r.max_residual, r.max_normalized, r.evaluations
    );
    assert_eq!(r.samples, 1_000_000);
    assert!(r.pass && r.max_residual <= 0.0, "{r:?}");
    assert!(r.margin >= 0.44, "{r:?}");
    // The local search drives H/‖x‖² to λ_max(M) from below.
    assert!(
        r.max_normalized <= lmax + 1e-9 && r.max_normalized > lmax - 1e-6,
        "{r:?}"
    );
}

#[test]
fn sampling_verifier_finds_the_violation_at_gamma_0_1() {
    let p = IsmhFjrParams::<f64>::paper_sim1();
    let point = at(&p, 0.1, 0.6, 0.03);
    let cert = FjrCertificate::evaluate(&point, 1.0, 0.05).unwrap();
    assert!(!cert.certified && cert.d[1] < 0.0, "{cert:#?}");
    let r = fjr_verification(&p, 0.1, 20_000);
    println!(
        "violation: H = {:.4} at x = {:?}",
        r.max_residual,
        r.argmax.as_slice()
    );
    assert!(!r.pass && r.max_residual > 0.0);
    // The reported point really violates: re-evaluate H = xᵀMx there.
    let m = hji_matrix(&point, 1.0, 0.05).unwrap();
    let x = r.argmax;
    assert!((x.dot(&(m * x)) - r.max_residual).abs() < 1e-9 * r.max_residual.max(1.0));
    assert!(x.iter().all(|v| v.abs() <= 1.0));
    let lmax = max_symmetric_eigenvalue(&m).unwrap();
    assert!(
        (r.max_normalized - lmax).abs() < 1e-6 * lmax.abs(),
        "{r:?} vs {lmax}"
    );
}

#[test]
fn true_gain_closed_form_hamiltonian_and_sweep_agree_with_the_spec() {
    let gains = [0.2019952, 0.2016628];
    let peaks = [7.053, 7.732];
    for (i, (name, p)) in sets().iter().enumerate() {
        let closed = closed_form_gain(p, 1.0).unwrap();
        let ham = closed_loop_gain(p, 1.0, DerivativeModel::Exact, true).unwrap();
        let sys = closed_loop_system(p, 1.0, DerivativeModel::Exact, true).unwrap();
        let direct = hinf_norm(&sys.a, &sys.b, &sys.c, &sys.d, 1e-12).unwrap();
        assert_eq!(direct.value, ham.value);
        println!(
            "{name}: true gain closed form {:.7} at {:.4} rad/s, Hamiltonian {:.7} at {:.4} \
             ({} iterations; spec {} at ≈{})",
            closed.value,
            closed.peak_frequency,
            ham.value,
            ham.peak_frequency,
            ham.iterations,
            gains[i],
            peaks[i]
        );
        assert!(rel(closed.value, gains[i]) < 1e-6, "{name}: {closed:?}");
        assert!(rel(ham.value, gains[i]) < 1e-6, "{name}: {ham:?}");
        assert!(
            rel(ham.value, closed.value) < 1e-10,
            "{ham:?} vs {closed:?}"
        );
        assert!(rel(closed.peak_frequency, peaks[i]) < 1e-3, "{closed:?}");
        assert!(
            rel(ham.peak_frequency, closed.peak_frequency) < 1e-3,
            "{ham:?}"
        );
        assert!(ham.upper_bound >= ham.value);
        // Frequency sweep, 1e-3 rad/s grid.
        let omegas: Vec<f64> = (0..=20_000).map(|k| k as f64 * 1e-3).collect();
        let (w, g) = frequency_sweep(&sys.a, &sys.b, &sys.c, &sys.d, &omegas)
            .unwrap()
            .into_iter()
            .fold((0.0, 0.0), |acc, wg| if wg.1 > acc.1 { wg } else { acc });
        assert!(rel(g, closed.value) < 1e-4, "{name}: sweep {g} at {w}");
        assert!(
            (w - closed.peak_frequency).abs() < 2e-3,
            "{name}: sweep peak {w}"
        );
        // The H∞ term does not change it (erratum E8).
        let off = closed_loop_gain(p, 1.0, DerivativeModel::Exact, false).unwrap();
        assert!(rel(off.value, closed.value) < 1e-9, "{off:?}");
        // It scales with ρ.
        let two = closed_form_gain(p, 2.0).unwrap();
        assert!(rel(two.value, 2.0 * closed.value) < 1e-15);
    }
}

#[test]
fn closed_loop_poles_match_the_spec() {
    let with_u0: [&[(f64, f64)]; 2] = [
        &[(-2.4998, 6.6141), (-19.984, 0.0), (-6280.0, 0.0)],
        &[(-2.4998, 7.3311), (-4.0664, 0.0), (-6270.9, 0.0)],
    ];
    let without: [&[(f64, f64)]; 2] = [
        &[(-2.4998, 6.6141), (-13.820, 0.0), (-36.180, 0.0)],
        &[(-2.4998, 7.3311), (-12.5, 18.541)],
    ];
    for (i, (name, p)) in sets().iter().enumerate() {
        for (on, expected) in [(true, with_u0[i]), (false, without[i])] {
            let poles = closed_loop_system(p, 1.0, DerivativeModel::Exact, on)
                .unwrap()
                .poles()
                .unwrap();
            for &(re, im) in expected {
                let hit = poles.iter().any(|z| {
                    (z.re - re).abs() < 1e-4 * re.abs().max(1.0) + 1e-4
                        && (z.im.abs() - im).abs() < 1e-4 * im.abs().max(1.0) + 1e-4
                });
                assert!(hit, "{name} u0 {on}: {re} ± {im}j not in {poles:?}");
            }
        }
    }
}

#[test]
fn nominal_derivative_gains_match_the_spec() {
    // (with u0, without u0) and approximate peak frequencies.
    let expected = [
        ((0.25325, 7.02), (0.28638, 6.95)),
        ((0.28212, 7.41), (0.26151, 7.76)),
    ];
    for (i, (name, p)) in sets().iter().enumerate() {
        let (on, off) = expected[i];
        for (hinf_on, (value, peak)) in [(true, on), (false, off)] {
            let g = closed_loop_gain(p, 1.0, DerivativeModel::Nominal, hinf_on).unwrap();
            println!(
                "{name}: nominal derivatives, u0 {}: {:.5} at {:.3} rad/s (spec {value} at ≈{peak})",
                if hinf_on { "on" } else { "off" },
                g.value,
                g.peak_frequency
            );
            assert!(rel(g.value, value) < 1e-3, "{name} {hinf_on}: {g:?}");
            assert!(
                (g.peak_frequency - peak).abs() < 0.01,
                "{name} {hinf_on}: {g:?}"
            );
            // Cross-check with a sweep around the peak.
            let sys = closed_loop_system(p, 1.0, DerivativeModel::Nominal, hinf_on).unwrap();
            let omegas: Vec<f64> = (0..=4000).map(|k| peak - 1.0 + k as f64 * 5e-4).collect();
            let best = frequency_sweep(&sys.a, &sys.b, &sys.c, &sys.d, &omegas)
                .unwrap()
                .into_iter()
                .fold(0.0, |acc: f64, (_, v)| acc.max(v));
            assert!(best <= g.value * (1.0 + 1e-12) && rel(best, g.value) < 1e-6);
        }
    }
}

#[test]
fn certified_gamma_bounds_the_true_gain_for_many_gain_sets() {
    let mut sets: Vec<IsmhFjrParams<f64>> =
        vec![IsmhFjrParams::paper_sim1(), IsmhFjrParams::paper_sim2()];
    // Non-paper gains: softer, lightly damped, stiffer link loops and other rotor loops.
    for (k_pc, k_dc, k_pf, k_df, b4, b6) in [
        (20.0, 8.0, 30.0, 2.0, 3.0, 50.0),
        (5.0, 1.0, 10.0, 1.0, 5.0, 100.0),
        (200.0, 30.0, 50.0, 5.0, 2.0, 10.0),
        (1.0, 3.0, 100.0, 10.0, 1.0, 5.0),
        (80.0, 2.0, 5.0, 0.2, 8.0, 40.0),
    ] {
        let mut p = IsmhFjrParams::paper_sim1();
        (p.k_pc, p.k_dc, p.k_pf, p.k_df, p.beta4, p.beta6) = (k_pc, k_dc, k_pf, k_df, b4, b6);
        sets.push(p);
    }
    for p in &sets {
        for rho in [0.3, 1.0, 3.0] {
            let truth = closed_form_gain(p, rho).unwrap();
            let ham = closed_loop_gain(p, rho, DerivativeModel::Exact, true).unwrap();
            assert!(
                rel(ham.value, truth.value) < 1e-8,
                "{p:?}: {ham:?} vs {truth:?}"
            );
            if rho >= feasible_rho_limit(p, CertificateTest::Exact).unwrap() {
                continue;
            }
            let exact = smallest_gamma(p, rho, CertificateTest::Exact).unwrap();
            let paper = smallest_gamma(p, rho, CertificateTest::Paper49).ok();
            assert!(
                exact.smallest_gamma >= truth.value * (1.0 - 1e-9),
                "k_pc {} k_dc {} ρ {rho}: certified {} < true {}",
                p.k_pc,
                p.k_dc,
                exact.smallest_gamma,
                truth.value
            );
            assert!(exact.witness.certified);
            if let Some(paper) = paper {
                assert!(paper.smallest_gamma >= exact.smallest_gamma * (1.0 - 1e-12));
            }
        }
    }
}

//! Independent references for the H∞ tests: a fixed-seed generator, σ_max(G(jω)) from
//! nalgebra's real SVD of the real form of G(jω) (not the crate's frequency response),
//! and a dense frequency sweep that resolves lightly damped peaks.

#![allow(dead_code)]

use nalgebra::{Complex, DMatrix};

/// SplitMix64: a fixed-seed generator, so every run tests the same systems.
pub struct Rng(u64);

impl Rng {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u = self.uniform().max(1e-300);
        let v = self.uniform();
        (-2.0 * u.ln()).sqrt() * (2.0 * std::f64::consts::PI * v).cos()
    }

    /// An r × c matrix of standard normals.
    pub fn matrix(&mut self, r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |_, _| self.normal())
    }

    /// A random stable n × n matrix: a random matrix shifted left of its abscissa.
    pub fn stable(&mut self, n: usize) -> DMatrix<f64> {
        let a = self.matrix(n, n);
        let abscissa = a
            .complex_eigenvalues()
            .iter()
            .map(|l| l.re)
            .fold(f64::NEG_INFINITY, f64::max);
        let shift = abscissa + self.range(0.05, 1.0);
        a - DMatrix::identity(n, n) * shift
    }
}

/// σ_max(C (jωI − A)⁻¹ B + D), evaluated as the largest singular value of the real
/// 2p × 2m form [[Re G, −Im G], [Im G, Re G]] (its singular values are those of G, each
/// twice).
pub fn sigma_max(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    w: f64,
) -> f64 {
    let n = a.nrows();
    let to_c = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
    let shifted = DMatrix::from_fn(n, n, |i, j| {
        Complex::new(-a[(i, j)], if i == j { w } else { 0.0 })
    });
    let x = shifted.lu().solve(&to_c(b)).expect("jω is no pole");
    let g = to_c(c) * x + to_c(d);
    let (p, m) = g.shape();
    let real = DMatrix::from_fn(2 * p, 2 * m, |i, j| {
        let z = g[(i % p, j % m)];
        match (i < p, j < m) {
            (true, true) | (false, false) => z.re,
            (true, false) => -z.im,
            (false, true) => z.im,
        }
    });
    real.singular_values().max()
}

/// The largest σ_max over a dense sweep: 4000 logarithmic frequencies from 10⁻⁴ to 10⁵
/// times the pole magnitudes' range, 0, and 801 frequencies across ±40 half-widths of
/// every complex pole, each best point refined by golden section. A lower bound of
/// ‖G‖∞ (up to the rounding of one evaluation) that owes nothing to the Hamiltonian.
pub fn swept_norm(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>, d: &DMatrix<f64>) -> f64 {
    let f = |w: f64| sigma_max(a, b, c, d, w);
    let poles = a.complex_eigenvalues();
    let mags: Vec<f64> = poles
        .iter()
        .map(|p| p.norm())
        .filter(|m| *m > 0.0)
        .collect();
    let lo = mags.iter().copied().fold(f64::INFINITY, f64::min).min(1.0) * 1e-4;
    let hi = mags.iter().copied().fold(0.0, f64::max).max(1.0) * 1e5;
    let mut grid: Vec<f64> = vec![0.0];
    let k = 4000;
    grid.extend((0..=k).map(|i| lo * (hi / lo).powf(i as f64 / k as f64)));
    for p in poles.iter().filter(|p| p.im > 0.0) {
        let width = p.re.abs().max(1e-300);
        for i in -400..=400 {
            let w = p.im + width * 40.0 * i as f64 / 400.0;
            if w >= 0.0 {
                grid.push(w);
            }
        }
    }
    grid.sort_by(f64::total_cmp);
    let values: Vec<f64> = grid.iter().map(|&w| f(w)).collect();
    let mut best = values.iter().copied().fold(0.0, f64::max);
    // Golden section between the neighbours of every local maximum within 1 % of the best.
    for i in 0..grid.len() {
        let left = if i == 0 { values[0] } else { values[i - 1] };
        let right = values.get(i + 1).copied().unwrap_or(values[i]);
        if values[i] >= left && values[i] >= right && values[i] >= 0.99 * best {
            let (mut x0, mut x1) = (grid[i.saturating_sub(1)], grid[(i + 1).min(grid.len() - 1)]);
            let r = 0.5 * (5f64.sqrt() - 1.0);
            for _ in 0..120 {
                let (m1, m2) = (x1 - r * (x1 - x0), x0 + r * (x1 - x0));
                let (f1, f2) = (f(m1), f(m2));
                best = best.max(f1).max(f2);
                if f1 > f2 {
                    x1 = m2;
                } else {
                    x0 = m1;
                }
            }
        }
    }
    best
}

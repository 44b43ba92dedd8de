//! The complex modulus from the relaxation modulus (paper, eqn 7):
//! `G*(ω) = G_qs + iω ∫_0^∞ e^{−iωt} ΔG(t) dt`, `ΔG = G(t) − G_qs`.
//!
//! `ΔG` is known on a (log-spaced) grid. Between neighbouring samples of one sign it is
//! interpolated as an exponential `a e^{−κ t}` (exact for Debye relaxation and accurate for
//! slowly varying power laws on a log grid), otherwise linearly; each piece is integrated
//! against `e^{−iωt}` in closed form, so there is no discretisation of the oscillation. The
//! integral ends at the last sample, where `ΔG` has relaxed.

/// `(G', G'')` at angular frequency `omega` from samples `(t_i, ΔG_i)`, `t` increasing.
pub fn complex_modulus(g_qs: f64, t: &[f64], delta_g: &[f64], omega: f64) -> (f64, f64) {
    let mut re = 0.0; // ∫ cos(ωt) ΔG dt
    let mut im = 0.0; // −∫ sin(ωt) ΔG dt
    for i in 0..t.len().saturating_sub(1) {
        let (t0, t1) = (t[i], t[i + 1]);
        let (y0, y1) = (delta_g[i], delta_g[i + 1]);
        let h = t1 - t0;
        if h <= 0.0 {
            continue;
        }
        let (cr, ci) = if y0 != 0.0 && y1 != 0.0 && (y0 > 0.0) == (y1 > 0.0) && y0 != y1 {
            // y = y0 e^{−κ (t − t0)} : ∫ e^{−(κ + iω) s} ds from 0 to h, times y0 e^{−iω t0}
            let kappa = (y0 / y1).ln() / h;
            exponential_piece(y0, kappa, omega, t0, h)
        } else {
            linear_piece(y0, y1, omega, t0, h)
        };
        re += cr;
        im += ci;
    }
    // iω (re + i im) = −ω im + i ω re
    (g_qs - omega * im, omega * re)
}

/// `∫_0^h y0 e^{−κ s} e^{−iω (t0 + s)} ds` as (real, imaginary).
fn exponential_piece(y0: f64, kappa: f64, omega: f64, t0: f64, h: f64) -> (f64, f64) {
    // ∫_0^h e^{−z s} ds = (1 − e^{−z h}) / z with z = κ + iω
    let (zr, zi) = (kappa, omega);
    let decay = (-kappa * h).exp();
    let (er, ei) = (decay * (omega * h).cos(), -decay * (omega * h).sin()); // e^{−zh}
    let (nr, ni) = (1.0 - er, -ei);
    let d = zr * zr + zi * zi;
    let (qr, qi) = if d * h * h < 1e-12 {
        // |z h| tiny: (1 − e^{−zh})/z → h (1 − z h/2)
        (h * (1.0 - 0.5 * zr * h), -0.5 * h * h * zi)
    } else {
        ((nr * zr + ni * zi) / d, (ni * zr - nr * zi) / d)
    };
    let (pr, pi) = ((omega * t0).cos(), -(omega * t0).sin()); // e^{−iω t0}
    (y0 * (qr * pr - qi * pi), y0 * (qr * pi + qi * pr))
}

/// `∫_0^h (y0 + (y1 − y0) s/h) e^{−iω (t0 + s)} ds` as (real, imaginary).
fn linear_piece(y0: f64, y1: f64, omega: f64, t0: f64, h: f64) -> (f64, f64) {
    let x = omega * h;
    // I0 = ∫_0^h e^{−iωs} ds, I1 = ∫_0^h (s/h) e^{−iωs} ds
    let (i0r, i0i, i1r, i1i) = if x.abs() < 1e-4 {
        (h * (1.0 - x * x / 6.0), -h * x / 2.0, h * (0.5 - x * x / 8.0), -h * x / 3.0)
    } else {
        let (s, c) = x.sin_cos();
        let i0r = s / omega;
        let i0i = (c - 1.0) / omega;
        // ∫_0^h s e^{−iωs} ds = [e^{−iωs}(1 + iωs)/ω²]_0^h
        let (er, ei) = (c, -s);
        let (ar, ai) = (1.0, x);
        let pr = er * ar - ei * ai - 1.0;
        let pi = er * ai + ei * ar;
        (i0r, i0i, pr / (omega * omega * h), pi / (omega * omega * h))
    };
    let (ar, ai) = (y0 * i0r + (y1 - y0) * i1r, y0 * i0i + (y1 - y0) * i1i);
    let (pr, pi) = ((omega * t0).cos(), -(omega * t0).sin());
    (ar * pr - ai * pi, ar * pi + ai * pr)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn log_grid(t0: f64, t1: f64, per_decade: usize) -> Vec<f64> {
        let decades = (t1 / t0).log10();
        let n = (decades * per_decade as f64).ceil() as usize;
        let mut t = vec![0.0];
        t.extend((0..=n).map(|i| t0 * 10f64.powf(i as f64 / per_decade as f64)));
        t
    }

    #[test]
    fn debye_relaxation_gives_the_maxwell_moduli() {
        for &tau in &[0.5, 10.0, 300.0] {
            let t = log_grid(0.01, 60.0 * tau, 20);
            let dg: Vec<f64> = t.iter().map(|t| (-t / tau).exp()).collect();
            for &omega in &[1e-4, 1e-2 / tau, 0.3 / tau, 1.0 / tau, 3.0 / tau, 30.0 / tau] {
                let (g1, g2) = complex_modulus(0.0, &t, &dg, omega);
                let wt = omega * tau;
                let e1 = wt * wt / (1.0 + wt * wt);
                let e2 = wt / (1.0 + wt * wt);
                assert!((g1 - e1).abs() < 1e-4, "tau {tau} omega {omega}: G' {g1} vs {e1}");
                assert!((g2 - e2).abs() < 1e-4, "tau {tau} omega {omega}: G'' {g2} vs {e2}");
            }
        }
    }

    #[test]
    fn linear_pieces_integrate_exactly() {
        // ΔG = 1/2 − t on [0, 1] passes through zero, so both pieces take the linear branch,
        // which is exact for a straight line; compare with a fine midpoint rule
        let t = [0.0, 0.5, 1.0];
        let dg = [0.5, 0.0, -0.5];
        let omega = 2.0f64;
        let (g1, g2) = complex_modulus(0.0, &t, &dg, omega);
        let n = 200_000;
        let (mut re, mut im) = (0.0, 0.0);
        for k in 0..n {
            let s = (k as f64 + 0.5) / n as f64;
            re += (0.5 - s) * (omega * s).cos() / n as f64;
            im -= (0.5 - s) * (omega * s).sin() / n as f64;
        }
        assert!((g1 - (-omega * im)).abs() < 1e-8, "{g1}");
        assert!((g2 - omega * re).abs() < 1e-8, "{g2}");
    }
}

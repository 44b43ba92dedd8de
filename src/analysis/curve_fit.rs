//! A user's curve fitted by the project's window rules (`jamrheo fit`): the same
//! [`fit_window`] that the validation table, `jamrheo query fits` and the report apply to the
//! campaigns' curves, on a CSV file with a header naming the columns `x`, `y` and optionally
//! `se` (any order, other columns ignored).
//!
//! With an `se` column, a point whose `y ≤ se` is not resolved above its own noise: the curve's
//! signal ends before it (as it ends before a non-positive `y`).

use crate::numerics::fits::{fit_window, LocalSlopeRule};
use serde::Serialize;
use thiserror::Error;

/// A curve read from CSV.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub se: Option<Vec<f64>>,
}

/// Why a CSV curve was refused (the field and what is allowed).
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum CurveError {
    #[error("the header must name the columns x and y (found: {0})")]
    Header(String),
    #[error("line {line}: {column} = {value:?} is not a finite number")]
    NotANumber { line: usize, column: &'static str, value: String },
    #[error("line {line}: x = {x} is not above the previous x = {previous} (x must increase)")]
    NotIncreasing { line: usize, x: String, previous: String },
    #[error("line {line}: {found} fields, the header has {expected}")]
    Fields { line: usize, found: usize, expected: usize },
    #[error("line {line}: se = {value} is negative (allowed: se ≥ 0)")]
    NegativeError { line: usize, value: String },
    #[error("the file holds no data lines")]
    Empty,
}

/// Reads a curve from CSV text (module docs).
pub fn parse_csv(text: &str) -> Result<Curve, CurveError> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or(CurveError::Empty)?;
    let names: Vec<String> = header.split(',').map(|h| h.trim().trim_matches('"').to_ascii_lowercase()).collect();
    let column = |n: &str| names.iter().position(|h| h == n);
    let (Some(ix), Some(iy)) = (column("x"), column("y")) else { return Err(CurveError::Header(names.join(", "))) };
    let ise = column("se");
    let mut c = Curve { x: Vec::new(), y: Vec::new(), se: ise.map(|_| Vec::new()) };
    for (i, l) in lines {
        let line = i + 1;
        let f: Vec<&str> = l.split(',').map(|v| v.trim()).collect();
        if f.len() != names.len() {
            return Err(CurveError::Fields { line, found: f.len(), expected: names.len() });
        }
        let number = |k: usize, column: &'static str| -> Result<f64, CurveError> {
            f[k].parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(|| CurveError::NotANumber {
                line,
                column,
                value: f[k].to_string(),
            })
        };
        let x = number(ix, "x")?;
        if let Some(&previous) = c.x.last() {
            if x <= previous {
                return Err(CurveError::NotIncreasing { line, x: f[ix].into(), previous: format!("{previous}") });
            }
        }
        c.x.push(x);
        c.y.push(number(iy, "y")?);
        if let (Some(k), Some(se)) = (ise, c.se.as_mut()) {
            let v = number(k, "se")?;
            if v < 0.0 {
                return Err(CurveError::NegativeError { line, value: f[k].into() });
            }
            se.push(v);
        }
    }
    if c.x.is_empty() {
        return Err(CurveError::Empty);
    }
    Ok(c)
}

/// The outcome of `jamrheo fit`, as its JSON prints it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FitReport {
    /// The fitted `d ln y / d ln x`, or `None` when refused.
    pub slope: Option<f64>,
    /// `[x_lo, x_hi]` of the window, or `None`.
    pub window: Option<[f64; 2]>,
    /// Standard error of the slope from the fit's residuals.
    pub se: Option<f64>,
    /// Points in the window (0 when refused).
    pub points: usize,
    /// The smallest and largest local slope inside the window.
    pub local_slopes: Option<[f64; 2]>,
    /// The rule, as stated by [`LocalSlopeRule::describe`].
    pub rule: String,
    /// Why the rule refused the curve, when it did.
    pub reason: Option<String>,
}

/// Fits `curve` by `rule` (module docs).
pub fn fit_curve(curve: &Curve, rule: &LocalSlopeRule) -> FitReport {
    let y: Vec<f64> = match &curve.se {
        Some(se) => curve.y.iter().zip(se).map(|(y, e)| if *y > *e { *y } else { 0.0 }).collect(),
        None => curve.y.clone(),
    };
    match fit_window(&curve.x, &y, rule) {
        Ok(w) => FitReport {
            slope: Some(w.fit.slope),
            window: Some([w.fit.t_min, w.fit.t_max]),
            se: Some(w.fit.slope_standard_error),
            points: w.fit.points,
            local_slopes: Some([w.local_slopes.0, w.local_slopes.1]),
            rule: w.rule,
            reason: None,
        },
        Err(e) => FitReport {
            slope: None,
            window: None,
            se: None,
            points: 0,
            local_slopes: None,
            rule: rule.describe(),
            reason: Some(e.to_string()),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_csv_curve_is_read_with_its_columns_in_any_order() {
        let c = parse_csv("se,y,x\n0.1,1,1\n0.1,0.5,4\n").unwrap();
        assert_eq!((c.x, c.y, c.se), (vec![1.0, 4.0], vec![1.0, 0.5], Some(vec![0.1, 0.1])));
        let c = parse_csv("x,y\n1,2\n").unwrap();
        assert_eq!(c.se, None);
    }

    #[test]
    fn bad_csv_is_refused_naming_the_line_and_field() {
        let e = |t: &str| parse_csv(t).unwrap_err().to_string();
        assert_eq!(e("t,y\n1,2\n"), "the header must name the columns x and y (found: t, y)");
        assert_eq!(e("x,y\n1,2\n2,nan\n"), "line 3: y = \"nan\" is not a finite number");
        assert_eq!(e("x,y\n1,2\n1,3\n"), "line 3: x = 1 is not above the previous x = 1 (x must increase)");
        assert_eq!(e("x,y\n1,2,3\n"), "line 2: 3 fields, the header has 2");
        assert_eq!(e("x,y,se\n1,2,-1\n"), "line 2: se = -1 is negative (allowed: se ≥ 0)");
        assert_eq!(e("x,y\n"), "the file holds no data lines");
    }

    #[test]
    fn points_not_resolved_above_their_error_end_the_signal() {
        let x: Vec<f64> = (0..=60).map(|i| 10f64.powf(i as f64 / 20.0)).collect();
        let y: Vec<f64> = x.iter().map(|x| x.powf(-0.6)).collect();
        let full = fit_curve(&Curve { x: x.clone(), y: y.clone(), se: None }, &LocalSlopeRule::RELAXATION);
        let w = full.window.unwrap();
        assert!(
            (full.slope.unwrap() + 0.6).abs() < 1e-9 && w[0] == 1.0 && (w[1] / 1e3 - 1.0).abs() < 1e-12,
            "{full:?}"
        );
        // an error of 0.02 leaves the signal where x^−0.6 > 0.02, x < 680
        let se = Some(vec![0.02; x.len()]);
        let cut = fit_curve(&Curve { x, y, se }, &LocalSlopeRule::RELAXATION);
        let w = cut.window.unwrap();
        assert!(w[1] < 0.02f64.powf(-1.0 / 0.6) && w[1] > 400.0, "{cut:?}");
    }
}

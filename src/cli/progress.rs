//! Progress bars (indicatif) for long runs: hidden when stderr is not a terminal or with
//! `--quiet`, uncoloured with `NO_COLOR`; elapsed time and ETA as human durations.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use jamrheo::engine::graph::JobKind;
use jamrheo::engine::store::ClaimedJob;
use jamrheo::protocol::{Axis, ProgressSink};

/// A [`ProgressSink`] drawing one indicatif bar.
pub struct Bar(ProgressBar);

impl Bar {
    /// A bar labelled `prefix`.
    pub fn new(prefix: &str) -> Self {
        let bar = ProgressBar::with_draw_target(Some(1), draw_target());
        bar.set_style(style("{prefix} [{elapsed}] {wide_bar:.cyan/blue} {pos}/{len} eta {eta} {msg}"));
        bar.set_prefix(prefix.to_string());
        Self(bar)
    }

    /// Removes the bar.
    pub fn finish(&self) {
        self.0.finish_and_clear();
    }
}

impl ProgressSink for Bar {
    fn report(&mut self, done: u64, total: u64, message: &str) {
        self.0.set_length(total);
        self.0.set_position(done);
        self.0.set_message(message.to_string());
    }

    /// Above the bar (it is hidden while the line is written).
    fn log(&mut self, line: &str) {
        use std::io::Write;
        self.0.suspend(|| {
            let _ = writeln!(std::io::stderr().lock(), "{line}");
        });
    }
}

/// Where bars draw: stderr, or nowhere with `--quiet`.
pub fn draw_target() -> ProgressDrawTarget {
    if super::style::quiet() {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    }
}

/// A bar style from a static template.
pub fn style(template: &str) -> ProgressStyle {
    ProgressStyle::with_template(template).expect("static template").progress_chars("=> ")
}

/// A job named by its protocol and grid point, e.g. `step δφ=1e-3 γ=1e-2 seed 3` (ω and γ0
/// of an oscillatory job; numbers in their shortest exact form).
pub fn job_label(job: &ClaimedJob) -> String {
    let mut label = job.kind.to_string();
    for (axis, value) in job.point.coordinates() {
        let name = match axis {
            Axis::Strain if job.kind == JobKind::Oscillatory => "γ0",
            _ => axis.symbol(),
        };
        if let Some(v) = value {
            label.push_str(&format!(" {name}={v:e}"));
        }
    }
    label + &format!(" seed {}", job.seed)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(kind: JobKind, dphi: Option<f64>, gamma: Option<f64>, omega: Option<f64>) -> ClaimedJob {
        ClaimedJob {
            id: 1,
            key: "3f2a1b9c".repeat(8),
            kind,
            seed: 3,
            point: jamrheo::protocol::GridPoint::default()
                .with(Axis::Offset, dphi)
                .with(Axis::Frequency, omega)
                .with(Axis::Strain, gamma),
            parameters: "{}".into(),
            attempts: 1,
            epoch: 1,
            isolate: false,
            inputs: Vec::new(),
        }
    }

    #[test]
    fn jobs_are_labelled_by_protocol_and_parameters() {
        assert_eq!(job_label(&job(JobKind::Step, Some(1e-3), Some(1e-2), None)), "step δφ=1e-3 γ=1e-2 seed 3");
        assert_eq!(
            job_label(&job(JobKind::Oscillatory, Some(-2.5e-3), Some(1e-4), Some(0.1))),
            "oscillatory δφ=-2.5e-3 ω=1e-1 γ0=1e-4 seed 3"
        );
        assert_eq!(job_label(&job(JobKind::Prepare, None, None, None)), "prepare seed 3");
    }
}

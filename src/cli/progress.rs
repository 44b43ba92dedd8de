//! Progress bars (indicatif) for long protocol runs; hidden when stderr is not a terminal.

use indicatif::{ProgressBar, ProgressStyle};
use jamrheo::protocol::ProgressSink;

/// A [`ProgressSink`] drawing one indicatif bar.
pub struct Bar(ProgressBar);

impl Bar {
    /// A bar labelled `prefix`.
    pub fn new(prefix: &str) -> Self {
        let bar = ProgressBar::new(1);
        bar.set_style(
            ProgressStyle::with_template("{prefix} [{elapsed_precise}] {wide_bar} {pos}/{len} {msg}")
                .expect("static template")
                .progress_chars("=> "),
        );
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
}

//! The one progress bar of the CLI: drawn on a terminal, hidden otherwise (CI logs).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar with `template` (indicatif's syntax) for `{pos}/{len}` progress.
pub fn bar(template: &str) -> ProgressBar {
    let bar = ProgressBar::new(0);
    if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        bar.set_style(ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()).progress_chars("=> "));
    } else {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    bar
}

/// The `(done, total)` callback the libraries take, moving `bar`.
pub fn callback(bar: &ProgressBar) -> impl Fn(usize, usize) + '_ {
    |done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    }
}

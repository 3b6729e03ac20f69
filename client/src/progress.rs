//! Progress bars on stderr (indicatif), fed by the streaming RPCs: one bar
//! for the pipeline's stages and one for the running stage. When stderr is
//! not a terminal the bars stay hidden and each finished stage is one plain
//! line instead, so logs stay readable.

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use polycube_api::pb;

/// The bars of one command.
pub struct Bars {
    multi: MultiProgress,
    overall: ProgressBar,
    stage: ProgressBar,
}

fn stage_name(stage: i32) -> &'static str {
    pb::Stage::name_of(stage)
}

impl Bars {
    /// Bars for `stages` stages.
    pub fn new(stages: u64) -> Self {
        let multi = MultiProgress::new();
        let overall = multi.add(ProgressBar::new(stages));
        overall.set_style(
            ProgressStyle::with_template("{prefix:>16} [{bar:30}] {pos}/{len} stages {elapsed}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        overall.set_prefix("pipeline");
        let stage = multi.add(ProgressBar::new(1000));
        stage.set_style(
            ProgressStyle::with_template("{prefix:>16} [{bar:30}] {percent:>3}% {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Bars {
            multi,
            overall,
            stage,
        }
    }

    /// A stage starts.
    pub fn started(&self, stage: i32, implementation: &str) {
        self.stage.reset();
        self.stage.set_prefix(stage_name(stage));
        self.stage.set_message(format!("({implementation})"));
    }

    /// The running stage reported progress.
    pub fn progress(&self, p: &pb::Progress) {
        if let Some(f) = p.fraction {
            self.stage.set_position((f.clamp(0.0, 1.0) * 1000.0) as u64);
        }
        self.stage
            .set_message(format!("({}) {}", p.implementation, p.message));
    }

    /// A stage finished.
    pub fn done(&self, r: &pb::StageResult) {
        self.stage.set_position(1000);
        self.overall.inc(1);
        self.line(&format!(
            "{:>16} done in {:.3} s ({})",
            stage_name(r.stage),
            r.seconds,
            r.implementation
        ));
    }

    /// A line above the bars (or on stderr when they are hidden).
    pub fn line(&self, text: &str) {
        if self.multi.is_hidden() {
            eprintln!("{text}");
        } else {
            let _ = self.multi.println(text);
        }
    }

    /// Removes the bars.
    pub fn finish(&self) {
        self.stage.finish_and_clear();
        self.overall.finish_and_clear();
        let _ = self.multi.clear();
    }
}

//! The command line's [`pipeline::Progress`]: notes on stderr and indicatif bars, hidden when
//! asked to be quiet (or when stdout carries JSON); and the one Ctrl-C handler of the process.

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Set by Ctrl-C; every long stage polls it (a fit keeps its best so far, others stop with
/// nothing written).
static CANCEL: AtomicBool = AtomicBool::new(false);
/// How many times Ctrl-C was pressed (a batch finishes its jobs on the first, abandons them on
/// the second).
static PRESSES: AtomicUsize = AtomicUsize::new(0);

/// The process's cancel flag, with the Ctrl-C handler installed on first use.
pub fn cancel_flag() -> &'static AtomicBool {
    static INSTALL: std::sync::Once = std::sync::Once::new();
    INSTALL.call_once(|| {
        let _ = ctrlc::set_handler(|| {
            PRESSES.fetch_add(1, Ordering::Relaxed);
            CANCEL.store(true, Ordering::Relaxed);
        });
    });
    &CANCEL
}

/// How many times Ctrl-C was pressed since [`cancel_flag`] installed the handler.
pub fn interrupts() -> usize {
    PRESSES.load(Ordering::Relaxed)
}

/// Progress on stderr.
pub struct Bars {
    notes: bool,
    multi: MultiProgress,
    bars: Mutex<Vec<ProgressBar>>,
    /// The current group counts jobs: its status is a job's name, not a loss.
    counting_jobs: AtomicBool,
}

impl Bars {
    /// Notes and bars on stderr: no notes with `quiet`, no bars with `quiet` or `json` (errors
    /// still reach stderr).
    pub fn new(quiet: bool, json: bool) -> Bars {
        Bars {
            notes: !quiet,
            multi: MultiProgress::with_draw_target(if quiet || json {
                ProgressDrawTarget::hidden()
            } else {
                ProgressDrawTarget::stderr()
            }),
            bars: Mutex::new(Vec::new()),
            counting_jobs: AtomicBool::new(false),
        }
    }

    fn bars(&self) -> std::sync::MutexGuard<'_, Vec<ProgressBar>> {
        self.bars.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl pipeline::Progress for Bars {
    fn note(&self, text: &str) {
        if self.notes {
            self.multi.suspend(|| eprintln!("{text}"));
        }
    }

    fn warn(&self, text: &str) {
        self.multi.suspend(|| eprintln!("{text}"));
    }

    fn begin(&self, task: &pipeline::Task) {
        let numbered = if task.bars > 1 || task.label == "restart" {
            " {prefix}"
        } else {
            ""
        };
        let jobs = task.unit == "jobs";
        self.counting_jobs.store(jobs, Ordering::Relaxed);
        let template = format!(
            "{}{numbered} [{{bar:30}}] {{pos}}/{{len}} {}  {{msg}}  {{elapsed}}{}",
            task.label,
            task.unit,
            if jobs { ", about {eta} left" } else { "" }
        );
        let style = ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
        let mut bars = self.bars();
        bars.clear();
        for k in 0..task.bars {
            let b = self.multi.add(ProgressBar::new(task.length));
            b.set_style(style.clone());
            b.set_prefix(k.to_string());
            bars.push(b);
        }
    }

    fn advance(&self, bar: usize, position: u64, status: Option<&str>) {
        if let Some(b) = self.bars().get(bar) {
            b.set_position(position);
            if let Some(s) = status {
                if self.counting_jobs.load(Ordering::Relaxed) {
                    b.set_message(format!("last: {s}"));
                } else {
                    b.set_message(format!("loss {s}"));
                }
            }
        }
    }

    fn end(&self) {
        for b in self.bars().drain(..) {
            b.finish_and_clear();
        }
    }
}

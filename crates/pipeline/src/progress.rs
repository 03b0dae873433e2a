//! How long work reports on itself: one trait every stage calls, implemented once by each front
//! end (progress bars in the command line, nothing in tests and batch jobs).

/// A group of progress bars a stage starts: `bars` bars of `length` units each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Task<'a> {
    /// What the stage does ("restart", "lifting", "aligning").
    pub label: &'a str,
    /// How many bars (one per restart; one for most stages).
    pub bars: usize,
    /// Units per bar.
    pub length: u64,
    /// What a unit is ("steps", "frames").
    pub unit: &'a str,
}

/// Receives a stage's notes and progress. Every method has a default that ignores it.
pub trait Progress: Sync {
    /// A line for people: what the stage is about to do, or a note about the input.
    fn note(&self, _text: &str) {}
    /// Something the user should see even when asking for quiet: a file hoipage removed or
    /// could not update.
    fn warn(&self, _text: &str) {}
    /// A group of bars starts; it replaces any earlier group.
    fn begin(&self, _task: &Task) {}
    /// Bar `bar` of the current group reached `position` units, with a short status (a loss).
    fn advance(&self, _bar: usize, _position: u64, _status: Option<&str>) {}
    /// The current group is done.
    fn end(&self) {}
}

/// Reports nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {}

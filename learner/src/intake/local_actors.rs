//! [`LocalActors`]: the actors a learner starts itself, as the intake sees them — processes
//! or threads, started and supervised by the caller. The intake polls them for deaths,
//! tells them which incarnations delivered, and waits for them at the end.

use std::time::Duration;

/// What changed among the slots since the last [`LocalActors::poll`].
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct SlotChanges {
    /// Slots whose successor was started.
    pub restarted: Vec<u32>,
    /// Slots given up on.
    pub retired: Vec<u32>,
}

impl SlotChanges {
    /// Whether nothing changed.
    pub fn is_empty(&self) -> bool {
        self.restarted.is_empty() && self.retired.is_empty()
    }
}

/// The actors a learner starts itself.
pub trait LocalActors {
    /// Restarts (or reports) the actors that ended since the last call, and frees what the
    /// dead left behind; returns the slots restarted and retired.
    ///
    /// # Errors
    /// If an actor cannot be replaced, or keeps dying and the run cannot go on without it.
    fn poll(&mut self) -> Result<SlotChanges, Box<dyn std::error::Error + Send + Sync>>;

    /// The highest incarnation in use.
    fn max_incarnation(&self) -> u32;

    /// Notes that actor `id`'s incarnation `incarnation` delivered an admissible batch (so
    /// that its slot is not taken for one that cannot work).
    fn delivered(&mut self, _id: u32, _incarnation: u32) {}

    /// True once SIGINT or SIGTERM reached the process (where the actors' medium watches
    /// for them).
    fn termination_requested(&self) -> bool {
        false
    }

    /// Waits up to `timeout` for the actors to end (after a shutdown message), calling
    /// `meanwhile` between checks; returns how many had to be killed or abandoned.
    fn shutdown(&mut self, timeout: Duration, meanwhile: &mut dyn FnMut()) -> usize;
}

//! Checkpoint tests: resumes are bit-exact, files written before are still read, broken
//! files are errors naming file and entry, failed saves leave the old checkpoint.

mod broken;
mod failed_save;
mod fixtures;
mod format;
mod hostile;
mod resume;

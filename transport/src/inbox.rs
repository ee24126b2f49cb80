//! The queue between whoever delivers messages (a zenoh callback on zenoh's own thread, or an
//! in-process sender) and the source that reads them, holding the one message a wait took.

use std::sync::mpsc::{self, Receiver, RecvTimeoutError, TryRecvError};
use std::time::Duration;

use crate::TransportError;

/// How many received messages a Zenoh source queues between zenoh's callback and its reader.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum InboxCapacity {
    /// No bound (as llpm always did): a reader that falls behind lets the queue, and the
    /// memory it holds, grow.
    #[default]
    Unbounded,
}

/// The delivering end of an [`Inbox`]; clones deliver into the same inbox.
#[derive(Debug)]
pub(crate) struct InboxSender<T>(mpsc::Sender<T>);

impl<T> Clone for InboxSender<T> {
    fn clone(&self) -> Self {
        Self(self.0.clone())
    }
}

impl<T> InboxSender<T> {
    /// Queues `msg`, or gives it back if the inbox is gone.
    pub fn send(&self, msg: T) -> Result<(), T> {
        self.0.send(msg).map_err(|e| e.0)
    }
}

/// The reading end: the queue, and the message a [`Inbox::wait`] took from it.
#[derive(Debug)]
pub(crate) struct Inbox<T> {
    rx: Receiver<T>,
    pending: Option<T>,
    /// What [`TransportError::Closed`] names once every sender is gone.
    senders: &'static str,
}

/// A new inbox of `capacity`; `senders` names the delivering end in errors.
pub(crate) fn inbox<T>(
    capacity: InboxCapacity,
    senders: &'static str,
) -> (InboxSender<T>, Inbox<T>) {
    let (tx, rx) = match capacity {
        InboxCapacity::Unbounded => mpsc::channel(),
    };
    let inbox = Inbox {
        rx,
        pending: None,
        senders,
    };
    (InboxSender(tx), inbox)
}

impl<T> Inbox<T> {
    /// The next message, if one is waiting (never blocks).
    ///
    /// # Errors
    /// [`TransportError::Closed`] once every sender is gone and nothing is left.
    pub fn try_next(&mut self) -> Result<Option<T>, TransportError> {
        if let Some(msg) = self.pending.take() {
            return Ok(Some(msg));
        }
        match self.rx.try_recv() {
            Ok(msg) => Ok(Some(msg)),
            Err(TryRecvError::Empty) => Ok(None),
            Err(TryRecvError::Disconnected) => Err(self.closed()),
        }
    }

    /// Whether a message is waiting for [`Self::try_next`], without taking it.
    pub fn has_pending(&mut self) -> bool {
        if self.pending.is_none() {
            self.pending = self.rx.try_recv().ok();
        }
        self.pending.is_some()
    }

    /// Sleeps until a message is waiting or `timeout` passed; the message stays for
    /// [`Self::try_next`].
    ///
    /// # Errors
    /// [`TransportError::Closed`] once every sender is gone and nothing is left.
    pub fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        if self.pending.is_some() {
            return Ok(());
        }
        match self.rx.recv_timeout(timeout) {
            Ok(msg) => {
                self.pending = Some(msg);
                Ok(())
            }
            Err(RecvTimeoutError::Timeout) => Ok(()),
            Err(RecvTimeoutError::Disconnected) => Err(self.closed()),
        }
    }

    fn closed(&self) -> TransportError {
        TransportError::Closed { what: self.senders }
    }
}

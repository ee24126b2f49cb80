//! The queue between whoever delivers messages (a zenoh callback on zenoh's own thread, or an
//! in-process sender) and the source that reads them, holding the one message a wait took.
//!
//! A bounded inbox never blocks its sender (a zenoh callback must not stall the session): when
//! it is full it drops a message, the newest or the oldest as its [`Overflow`] says, and counts
//! it ([`Inbox::dropped`]).

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use crate::TransportError;

/// How many received messages a Zenoh source queues between zenoh's callback and its reader.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[non_exhaustive]
pub enum InboxCapacity {
    /// No bound: a reader that falls behind lets the queue, and the memory it holds, grow.
    /// For in-process senders, which are the reader's own threads.
    #[default]
    Unbounded,
    /// At most `messages` waiting; the Zenoh sources also drop, before copying it, any
    /// message longer than `message_bytes`, so that a flood holds at most
    /// `messages × message_bytes` bytes.
    Bounded {
        /// Most messages waiting.
        messages: usize,
        /// Longest message accepted, in bytes.
        message_bytes: usize,
    },
}

impl InboxCapacity {
    /// The longest message a bounded inbox takes; `None` when unbounded.
    pub fn message_bytes(&self) -> Option<usize> {
        match *self {
            InboxCapacity::Unbounded => None,
            InboxCapacity::Bounded { message_bytes, .. } => Some(message_bytes),
        }
    }

    /// Whether a message of `len` bytes may be queued at all.
    pub fn admits_len(&self, len: usize) -> bool {
        match *self {
            InboxCapacity::Unbounded => true,
            InboxCapacity::Bounded { message_bytes, .. } => len <= message_bytes,
        }
    }
}

/// Which message a full bounded inbox drops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Overflow {
    /// The one arriving (rollouts: those queued first are as good, and are older).
    DropNewest,
    /// The oldest waiting (weights: only the newest matter).
    DropOldest,
}

#[derive(Debug)]
struct Shared<T> {
    queue: Mutex<VecDeque<T>>,
    ready: Condvar,
    /// `usize::MAX` for an unbounded inbox.
    limit: usize,
    capacity: InboxCapacity,
    overflow: Overflow,
    dropped: AtomicU64,
    /// Live senders; the inbox is closed when it reaches 0.
    senders: AtomicU64,
    /// Whether the reading end is gone.
    reader_gone: std::sync::atomic::AtomicBool,
}

impl<T> Shared<T> {
    fn lock(&self) -> MutexGuard<'_, VecDeque<T>> {
        self.queue.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// The delivering end of an [`Inbox`]; clones deliver into the same inbox.
#[derive(Debug)]
pub(crate) struct InboxSender<T>(Arc<Shared<T>>);

impl<T> Clone for InboxSender<T> {
    fn clone(&self) -> Self {
        self.0.senders.fetch_add(1, Ordering::SeqCst);
        Self(Arc::clone(&self.0))
    }
}

impl<T> Drop for InboxSender<T> {
    fn drop(&mut self) {
        if self.0.senders.fetch_sub(1, Ordering::SeqCst) == 1 {
            // Wake a reader waiting for a message that will never come.
            let _guard = self.0.lock();
            self.0.ready.notify_all();
        }
    }
}

impl<T> InboxSender<T> {
    /// Queues `msg` (a full bounded inbox drops one message and counts it), or gives it back
    /// if the inbox is gone.
    pub fn send(&self, msg: T) -> Result<(), T> {
        let shared = &self.0;
        if shared.reader_gone.load(Ordering::SeqCst) {
            return Err(msg);
        }
        let mut queue = shared.lock();
        if queue.len() >= shared.limit {
            shared.dropped.fetch_add(1, Ordering::Relaxed);
            match shared.overflow {
                Overflow::DropNewest => return Ok(()),
                Overflow::DropOldest => {
                    queue.pop_front();
                }
            }
        }
        queue.push_back(msg);
        shared.ready.notify_one();
        Ok(())
    }
}

impl<T> InboxSender<T> {
    /// Queues a copy of a received message of `len` bytes (`copy` makes it), as [`Self::send`];
    /// a message longer than the capacity allows is counted as dropped without being copied.
    pub fn send_copy(&self, len: usize, copy: impl FnOnce() -> T) {
        if self.0.capacity.admits_len(len) {
            let _ = self.send(copy());
        } else {
            self.0.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

/// The reading end: the queue, and the message a [`Inbox::wait`] took from it.
#[derive(Debug)]
pub(crate) struct Inbox<T> {
    shared: Arc<Shared<T>>,
    pending: Option<T>,
    /// What [`TransportError::Closed`] names once every sender is gone.
    senders: &'static str,
}

impl<T> Drop for Inbox<T> {
    fn drop(&mut self) {
        self.shared.reader_gone.store(true, Ordering::SeqCst);
    }
}

/// A new inbox of `capacity` that drops as `overflow` says when full; `senders` names the
/// delivering end in errors.
pub(crate) fn inbox<T>(
    capacity: InboxCapacity,
    overflow: Overflow,
    senders: &'static str,
) -> (InboxSender<T>, Inbox<T>) {
    let limit = match capacity {
        InboxCapacity::Unbounded => usize::MAX,
        InboxCapacity::Bounded { messages, .. } => messages.max(1),
    };
    let shared = Arc::new(Shared {
        queue: Mutex::new(VecDeque::new()),
        ready: Condvar::new(),
        limit,
        capacity,
        overflow,
        dropped: AtomicU64::new(0),
        senders: AtomicU64::new(1),
        reader_gone: std::sync::atomic::AtomicBool::new(false),
    });
    let inbox = Inbox {
        shared: Arc::clone(&shared),
        pending: None,
        senders,
    };
    (InboxSender(shared), inbox)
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
        let msg = self.shared.lock().pop_front();
        match msg {
            Some(msg) => Ok(Some(msg)),
            None if self.closed() => Err(self.closed_error()),
            None => Ok(None),
        }
    }

    /// Whether a message is waiting for [`Self::try_next`], without taking it.
    pub fn has_pending(&mut self) -> bool {
        if self.pending.is_none() {
            self.pending = self.shared.lock().pop_front();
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
        let deadline = Instant::now() + timeout;
        let mut queue = self.shared.lock();
        loop {
            if let Some(msg) = queue.pop_front() {
                self.pending = Some(msg);
                return Ok(());
            }
            if self.closed() {
                return Err(self.closed_error());
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(());
            }
            queue = self
                .shared
                .ready
                .wait_timeout(queue, left)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }

    /// Messages dropped so far because the inbox was full or a message too long.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    fn closed(&self) -> bool {
        self.shared.senders.load(Ordering::SeqCst) == 0
    }

    fn closed_error(&self) -> TransportError {
        TransportError::Closed { what: self.senders }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounded(n: usize) -> InboxCapacity {
        InboxCapacity::Bounded {
            messages: n,
            message_bytes: 100,
        }
    }

    fn drain(inbox: &mut Inbox<u32>) -> Vec<u32> {
        std::iter::from_fn(|| inbox.try_next().unwrap()).collect()
    }

    #[test]
    fn a_full_inbox_drops_the_newest_or_the_oldest_and_counts_them() {
        let (tx, mut rx) = inbox(bounded(3), Overflow::DropNewest, "test");
        for i in 0..10 {
            tx.send(i).unwrap();
        }
        assert_eq!((drain(&mut rx), rx.dropped()), (vec![0, 1, 2], 7));
        let (tx, mut rx) = inbox(bounded(3), Overflow::DropOldest, "test");
        for i in 0..10 {
            tx.send(i).unwrap();
        }
        assert_eq!((drain(&mut rx), rx.dropped()), (vec![7, 8, 9], 7));
        // A message that waits in `pending` is not counted against the bound twice.
        tx.send(1).unwrap();
        assert!(rx.has_pending());
        assert!(InboxCapacity::Unbounded.admits_len(usize::MAX));
        assert!(bounded(1).admits_len(100) && !bounded(1).admits_len(101));
    }

    #[test]
    fn an_unbounded_inbox_keeps_everything_in_order() {
        let (tx, mut rx) = inbox(InboxCapacity::Unbounded, Overflow::DropNewest, "test");
        for i in 0..10_000 {
            tx.send(i).unwrap();
        }
        assert_eq!(drain(&mut rx), (0..10_000).collect::<Vec<_>>());
        assert_eq!(rx.dropped(), 0);
    }

    #[test]
    fn a_wait_wakes_on_a_message_and_closing_is_seen_after_the_last_message() {
        let (tx, mut rx) = inbox(bounded(4), Overflow::DropNewest, "test senders");
        let tx2 = tx.clone();
        let sent_at = std::sync::Arc::new(std::sync::Mutex::new(None));
        let stamp = std::sync::Arc::clone(&sent_at);
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(30));
            *stamp.lock().unwrap() = Some(Instant::now());
            tx2.send(5).unwrap();
        });
        // A wait of a minute that the message ends: it returns after the send, with the
        // message there, and not by its timeout.
        let timeout = Duration::from_secs(60);
        let start = Instant::now();
        rx.wait(timeout).unwrap();
        let woke = Instant::now();
        t.join().unwrap();
        let sent = sent_at.lock().unwrap().expect("sent");
        assert!(
            woke >= sent,
            "the wait returned before the message was sent"
        );
        assert!(
            woke - start < timeout,
            "the wait ran to its timeout: not woken"
        );
        assert!(rx.has_pending(), "woken without the message");
        tx.send(6).unwrap();
        drop(tx);
        assert_eq!(rx.try_next().unwrap(), Some(5));
        assert_eq!(rx.try_next().unwrap(), Some(6));
        let err = rx.try_next().unwrap_err();
        assert!(err.to_string().contains("test senders"), "{err}");
        assert!(rx.wait(Duration::from_secs(10)).is_err());
        // A sender whose inbox is gone gets its message back.
        let (tx, rx) = inbox::<u32>(bounded(4), Overflow::DropNewest, "test");
        drop(rx);
        assert_eq!(tx.send(3), Err(3));
    }
}

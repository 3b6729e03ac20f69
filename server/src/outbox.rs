//! The events of a streaming call that runs while holding a mesh's lock. A
//! client that stops reading must not keep the mesh locked, so nothing is
//! awaited while the lock is held: events go into the stream's channel if
//! there is room and otherwise wait here, in order (a call posts a handful
//! per stage, so this stays small), and progress reports are dropped while
//! anything waits, so they never overtake a stage's start or result. Once
//! the lock is released the waiting events are sent, giving up on a client
//! that reads nothing for [`STALLED`].

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use tokio::sync::mpsc::{self, error::TrySendError};
use tonic::Status;

/// How long a client may leave a finished call's events unread.
pub const STALLED: Duration = Duration::from_secs(60);

/// Events to one client.
pub struct Outbox<T> {
    tx: mpsc::Sender<Result<T, Status>>,
    waiting: VecDeque<Result<T, Status>>,
    backlog: Arc<AtomicBool>,
    gone: bool,
}

impl<T> Outbox<T> {
    /// Events into `tx`.
    pub fn new(tx: mpsc::Sender<Result<T, Status>>) -> Self {
        Outbox {
            tx,
            waiting: VecDeque::new(),
            backlog: Arc::new(AtomicBool::new(false)),
            gone: false,
        }
    }

    /// The flag a progress sink checks: set while events wait here.
    pub fn backlog(&self) -> Arc<AtomicBool> {
        self.backlog.clone()
    }

    /// The client has hung up.
    pub fn is_gone(&self) -> bool {
        self.gone || self.tx.is_closed()
    }

    /// Queues `event` without waiting.
    pub fn post(&mut self, event: Result<T, Status>) {
        self.waiting.push_back(event);
        self.flush();
    }

    fn flush(&mut self) {
        while let Some(e) = self.waiting.pop_front() {
            match self.tx.try_send(e) {
                Ok(()) => {}
                Err(TrySendError::Full(e)) => {
                    self.waiting.push_front(e);
                    break;
                }
                Err(TrySendError::Closed(_)) => {
                    self.gone = true;
                    self.waiting.clear();
                }
            }
        }
        self.backlog
            .store(!self.waiting.is_empty(), Ordering::SeqCst);
    }

    /// Sends what waits, then `last`, waiting for the client (call with no
    /// lock held); gives up on a client that reads nothing for [`STALLED`].
    pub async fn finish(mut self, last: Option<Result<T, Status>>) {
        self.waiting.extend(last);
        while let Some(e) = self.waiting.pop_front() {
            match tokio::time::timeout(STALLED, self.tx.send(e)).await {
                Ok(Ok(())) => {}
                Ok(Err(_)) | Err(_) => return,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn nothing_waits_for_a_client_that_does_not_read_and_order_is_kept() {
        let (tx, mut rx) = mpsc::channel::<Result<u32, Status>>(2);
        let mut out = Outbox::new(tx);
        for i in 0..5 {
            out.post(Ok(i));
        }
        assert!(out.backlog().load(Ordering::SeqCst));
        let reader = tokio::spawn(async move {
            let mut got = Vec::new();
            while let Some(Ok(v)) = rx.recv().await {
                got.push(v);
            }
            got
        });
        out.finish(Some(Ok(5))).await;
        assert_eq!(reader.await.unwrap(), [0, 1, 2, 3, 4, 5]);
    }

    #[tokio::test]
    async fn a_client_that_hung_up_is_noticed() {
        let (tx, rx) = mpsc::channel::<Result<u32, Status>>(1);
        let mut out = Outbox::new(tx);
        drop(rx);
        out.post(Ok(1));
        assert!(out.is_gone());
    }
}

//! An in-process bus: two ends joined by lock-free single-producer rings, so a
//! stand-in peer can run on its own thread without any lock on the loop's side.

use std::time::{Duration, Instant};

use can_protocol::Frame;

use super::{realtime_now_ns, Bus, BusError, RxFrame};

/// One end of an in-process bus pair. What one end sends, the other receives.
#[derive(Debug)]
pub struct LoopbackBus {
    tx: rtrb::Producer<RxFrame>,
    rx: rtrb::Consumer<RxFrame>,
}

impl LoopbackBus {
    /// Two connected ends, each direction buffering `capacity` frames.
    pub fn pair(capacity: usize) -> (LoopbackBus, LoopbackBus) {
        let (a_tx, b_rx) = rtrb::RingBuffer::new(capacity);
        let (b_tx, a_rx) = rtrb::RingBuffer::new(capacity);
        (LoopbackBus { tx: a_tx, rx: a_rx }, LoopbackBus { tx: b_tx, rx: b_rx })
    }

    /// True when the other end was dropped and nothing is left to read.
    pub fn peer_gone(&self) -> bool {
        self.tx.is_abandoned() && self.rx.is_empty()
    }
}

impl Bus for LoopbackBus {
    fn try_recv(&mut self) -> Result<Option<RxFrame>, BusError> {
        Ok(self.rx.pop().ok())
    }

    fn send(&mut self, frame: &Frame) -> Result<(), BusError> {
        let rx_frame = RxFrame { frame: *frame, timestamp_ns: Some(realtime_now_ns()) };
        self.tx.push(rx_frame).map_err(|_| BusError::TxQueueFull)
    }

    fn wait_readable(&mut self, timeout: Duration) -> Result<bool, BusError> {
        // Only the stepped clock waits; a short sleep keeps this simple and lock-free.
        let start = Instant::now();
        loop {
            if !self.rx.is_empty() {
                return Ok(true);
            }
            if self.rx.is_abandoned() || start.elapsed() >= timeout {
                return Ok(false);
            }
            std::thread::sleep(Duration::from_micros(50));
        }
    }

    fn is_closed(&self) -> bool {
        self.peer_gone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use can_protocol::CanId;

    #[test]
    fn frames_cross_in_order_and_a_full_ring_is_an_error() {
        let (mut a, mut b) = LoopbackBus::pair(2);
        let f1 = Frame::new(CanId::Standard(1), &[1]).unwrap();
        let f2 = Frame::new(CanId::Standard(2), &[2, 2]).unwrap();
        a.send(&f1).unwrap();
        a.send(&f2).unwrap();
        assert!(matches!(a.send(&f1), Err(BusError::TxQueueFull)));
        assert_eq!(b.try_recv().unwrap().unwrap().frame, f1);
        assert_eq!(b.try_recv().unwrap().unwrap().frame, f2);
        assert!(b.try_recv().unwrap().is_none());
        assert!(!b.wait_readable(Duration::from_millis(1)).unwrap());
        drop(a);
        assert!(b.peer_gone());
    }
}

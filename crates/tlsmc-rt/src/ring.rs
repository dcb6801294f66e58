//! A wait-free single-producer single-consumer ring of fixed-width sample rows, all safe code:
//! each row is `W` `f64`s stored as `AtomicU64` bits. The real-time loop pushes (never blocks,
//! never allocates; a full ring drops the row and counts it), a logger thread drains to a file.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::Arc;

struct Shared<const W: usize> {
    slots: Box<[[AtomicU64; W]]>,
    /// Rows pushed (written by the producer only).
    head: AtomicUsize,
    /// Rows popped (written by the consumer only).
    tail: AtomicUsize,
    dropped: AtomicU64,
}

/// The loop's end.
pub struct Producer<const W: usize> {
    shared: Arc<Shared<W>>,
}

/// The logger's end.
pub struct Consumer<const W: usize> {
    shared: Arc<Shared<W>>,
}

/// A ring of `capacity` rows (allocated here, once).
pub fn ring<const W: usize>(capacity: usize) -> (Producer<W>, Consumer<W>) {
    let slots = (0..capacity.max(1)).map(|_| std::array::from_fn(|_| AtomicU64::new(0))).collect();
    let shared = Arc::new(Shared {
        slots,
        head: AtomicUsize::new(0),
        tail: AtomicUsize::new(0),
        dropped: AtomicU64::new(0),
    });
    (Producer { shared: shared.clone() }, Consumer { shared })
}

impl<const W: usize> Producer<W> {
    /// Appends a row; `false` (and one more dropped row counted) if the ring is full.
    pub fn push(&mut self, row: &[f64; W]) -> bool {
        let s = &*self.shared;
        let head = s.head.load(Ordering::Relaxed);
        let tail = s.tail.load(Ordering::Acquire);
        if head - tail == s.slots.len() {
            s.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        let slot = &s.slots[head % s.slots.len()];
        for (cell, v) in slot.iter().zip(row) {
            cell.store(v.to_bits(), Ordering::Relaxed);
        }
        s.head.store(head + 1, Ordering::Release);
        true
    }

    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }
}

impl<const W: usize> Consumer<W> {
    /// Takes the oldest row, if any.
    pub fn pop(&mut self) -> Option<[f64; W]> {
        let s = &*self.shared;
        let tail = s.tail.load(Ordering::Relaxed);
        let head = s.head.load(Ordering::Acquire);
        if tail == head {
            return None;
        }
        let slot = &s.slots[tail % s.slots.len()];
        let row = std::array::from_fn(|i| f64::from_bits(slot[i].load(Ordering::Relaxed)));
        s.tail.store(tail + 1, Ordering::Release);
        Some(row)
    }

    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// True once the producer is gone (so after a final drain nothing more can come).
    pub fn producer_gone(&self) -> bool {
        Arc::strong_count(&self.shared) == 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifo_and_full_rings_count_drops() {
        let (mut p, mut c) = ring::<2>(3);
        assert!(p.push(&[1.0, 2.0]));
        assert!(p.push(&[3.0, 4.0]));
        assert!(p.push(&[5.0, 6.0]));
        assert!(!p.push(&[7.0, 8.0]));
        assert_eq!(p.dropped(), 1);
        assert_eq!(c.pop(), Some([1.0, 2.0]));
        assert!(p.push(&[9.0, 10.0]));
        assert_eq!(c.pop(), Some([3.0, 4.0]));
        assert_eq!(c.pop(), Some([5.0, 6.0]));
        assert_eq!(c.pop(), Some([9.0, 10.0]));
        assert_eq!(c.pop(), None);
        assert!(!c.producer_gone());
        drop(p);
        assert!(c.producer_gone());
    }

    #[test]
    fn across_threads_every_row_arrives_in_order() {
        let (mut p, mut c) = ring::<3>(64);
        let n = 200_000u32;
        let t = std::thread::spawn(move || {
            let mut k = 0u32;
            while k < n {
                let v = f64::from(k);
                if p.push(&[v, -v, v * 0.5]) {
                    k += 1;
                } else {
                    std::hint::spin_loop();
                }
            }
        });
        let mut next = 0u32;
        while next < n {
            if let Some(row) = c.pop() {
                let v = f64::from(next);
                assert_eq!(row, [v, -v, v * 0.5]);
                next += 1;
            }
        }
        t.join().unwrap();
        assert_eq!(c.pop(), None);
    }
}

//! A fixed-bin latency histogram (1 µs bins, preallocated), so percentiles cost nothing in the loop.

/// Counts of microsecond values in `[0, bins)`, with an overflow count and the exact maximum.
#[derive(Clone, Debug)]
pub struct Histogram {
    bins: Vec<u64>,
    overflow: u64,
    count: u64,
    max_us: f64,
    sum_us: f64,
}

impl Histogram {
    /// A histogram of 1 µs bins up to `range_us` (allocates once, here).
    pub fn new(range_us: usize) -> Self {
        Self {
            bins: vec![0; range_us.max(1)],
            overflow: 0,
            count: 0,
            max_us: 0.0,
            sum_us: 0.0,
        }
    }

    /// Records one value (µs; negative values count as 0).
    pub fn record(&mut self, us: f64) {
        let v = if us.is_finite() { us.max(0.0) } else { f64::MAX };
        self.count += 1;
        self.sum_us += v;
        if v > self.max_us {
            self.max_us = v;
        }
        let bin = v as usize;
        match self.bins.get_mut(bin) {
            Some(b) => *b += 1,
            None => self.overflow += 1,
        }
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    pub fn max(&self) -> f64 {
        self.max_us
    }

    pub fn mean(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.sum_us / self.count as f64
        }
    }

    /// The `q`-quantile (0..=1) as the upper edge of its bin (µs); the maximum if it lies past the range.
    /// `None` for an empty histogram.
    pub fn quantile(&self, q: f64) -> Option<f64> {
        if self.count == 0 {
            return None;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, &c) in self.bins.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return Some(((i + 1) as f64).min(self.max_us.max(i as f64)));
            }
        }
        Some(self.max_us)
    }

    /// `{"count", "p50", "p99", "p99_9", "max", "mean"}` in µs.
    pub fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "count": self.count,
            "p50": self.quantile(0.5),
            "p99": self.quantile(0.99),
            "p99_9": self.quantile(0.999),
            "max": if self.count == 0 { None } else { Some(self.max_us) },
            "mean": self.mean(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_of_a_known_spread() {
        let mut h = Histogram::new(1000);
        assert_eq!(h.quantile(0.5), None);
        for v in 0..1000 {
            h.record(f64::from(v) + 0.5);
        }
        assert_eq!(h.count(), 1000);
        assert_eq!(h.quantile(0.5), Some(500.0));
        assert_eq!(h.quantile(0.99), Some(990.0));
        assert_eq!(h.quantile(0.999), Some(999.0));
        assert!((h.max() - 999.5).abs() < 1e-12);
        h.record(5000.0);
        assert_eq!(h.quantile(1.0), Some(5000.0));
        assert!((h.mean() - (500_000.0 + 5000.0) / 1001.0).abs() < 1e-9);
    }

    #[test]
    fn a_quantile_never_exceeds_the_maximum() {
        let mut h = Histogram::new(100);
        h.record(3.2);
        h.record(3.4);
        assert_eq!(h.quantile(0.5), Some(3.4));
        h.record(-1.0);
        assert_eq!(h.quantile(0.0), Some(1.0_f64.min(3.4)));
    }
}

//! What a bridge counts per sender: messages, the sequence numbers that never came, and
//! the one-way latency as a histogram.

use wire::BridgeLinkWire;

use crate::net::unix_ns;

/// Latency histogram bins: logarithmic, [`BIN_RATIO`] apart from 1 µs up (≈ 2 % resolution;
/// the last bin holds everything beyond ~50 s), so that percentiles of a long run cost
/// nothing to keep.
const BINS: usize = 900;
const BIN_RATIO: f64 = 1.02;

/// One sender as this bridge receives it.
pub(crate) struct Inbound {
    next_seq: Option<u64>,
    messages: u64,
    lost: u64,
    latency_bins: Vec<u64>,
    latency_max_us: f64,
}

impl Default for Inbound {
    fn default() -> Self {
        Self {
            next_seq: None,
            messages: 0,
            lost: 0,
            latency_bins: vec![0; BINS],
            latency_max_us: 0.0,
        }
    }
}

impl Inbound {
    pub(crate) fn receive(&mut self, seq: u64, sent_ns: u64) {
        if let Some(expected) = self.next_seq
            && seq > expected
        {
            self.lost += seq - expected;
        }
        self.next_seq = Some(seq + 1);
        self.messages += 1;
        let latency_us = unix_ns().saturating_sub(sent_ns) as f64 / 1000.0;
        self.latency_max_us = self.latency_max_us.max(latency_us);
        let bin = if latency_us <= 1.0 {
            0
        } else {
            ((latency_us.ln() / BIN_RATIO.ln()) as usize + 1).min(BINS - 1)
        };
        self.latency_bins[bin] += 1;
    }

    /// The latency below which a share `q` of the messages came (the upper edge of the
    /// bin that holds it, capped by the largest seen).
    pub(crate) fn quantile_us(&self, q: f64) -> f64 {
        let total: u64 = self.latency_bins.iter().sum();
        if total == 0 {
            return 0.0;
        }
        let rank = (q * total as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (bin, &count) in self.latency_bins.iter().enumerate() {
            seen += count;
            if seen >= rank {
                return BIN_RATIO.powi(bin as i32).min(self.latency_max_us);
            }
        }
        self.latency_max_us
    }

    pub(crate) fn stats(&self, from: &str, to: &str) -> BridgeLinkWire {
        BridgeLinkWire {
            messages: self.messages,
            lost: self.lost,
            latency_p50_us: self.quantile_us(0.5),
            latency_p99_us: self.quantile_us(0.99),
            latency_max_us: self.latency_max_us,
            ..BridgeLinkWire::new(from, to)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Percentiles from the histogram against the sorted latencies, within a bin.
    #[test]
    fn latency_quantiles_match_the_sorted_samples_within_a_bin() {
        let mut inbound = Inbound::default();
        let mut samples: Vec<f64> = (0..5000)
            .map(|k| 20.0 + (k * 37 % 4999) as f64 * 0.7)
            .collect();
        for &us in &samples {
            // Pretend the message was sent `us` ago.
            inbound.receive(inbound.messages, unix_ns() - (us * 1000.0) as u64);
        }
        samples.sort_by(f64::total_cmp);
        for q in [0.5, 0.99] {
            let exact = samples[(q * samples.len() as f64).ceil() as usize - 1];
            let got = inbound.quantile_us(q);
            // Up to one bin above (the clock moved on meanwhile: a few µs).
            assert!(
                got >= exact * 0.999 && got <= exact * BIN_RATIO * BIN_RATIO + 5.0,
                "q {q}: {got} vs {exact}"
            );
        }
    }

    #[test]
    fn inbound_counts_gaps_as_lost() {
        let mut inbound = Inbound::default();
        for seq in [0, 1, 2, 5, 6, 9] {
            inbound.receive(seq, unix_ns());
        }
        let stats = inbound.stats("a", "b");
        assert_eq!(stats.messages, 6);
        assert_eq!(stats.lost, 4);
        assert!(stats.latency_max_us >= stats.latency_p50_us);
    }
}

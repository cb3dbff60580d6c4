//! How far an agent trusts its own λ̂7: the warm-up ends when the certificate
//! (`Estimates::lambda7_bound`, [`crate::eigen`]) says the estimate is good, and the barrier
//! never acts on more than the certificate allows (docs/design/estimation.md).

use scenario::ControlLaw;

use crate::AgentConfig;

/// How fast the smoothed certificate follows a rise of the bound, s: within a few agent
/// steps of a real loss of accuracy, but a one-step spike (the bound of a step on which a
/// link came or went) moves it little.
const RISE_TIME: f64 = 0.1;
/// How fast it lets go once the bound has fallen again, s, at the least: the estimate
/// that was off is trusted again over about the time it takes the estimate to converge,
/// and where the power iteration's own time constant `1/(k2 (λ̂8 − λ̂7))` is longer (a
/// radio's k2 is bound by its late states) over that ([`fall_time`]).
const FALL_TIME: f64 = 1.0;

/// The smoothed certificate's fall time for the estimates `lambda7_hat`, `lambda8_hat`:
/// [`FALL_TIME`], or the power iteration's time constant where that is longer, at most
/// `controller.warmup_cap`.
fn fall_time(cfg: &AgentConfig, lambda7_hat: f64, lambda8_hat: f64) -> f64 {
    let rate = cfg.gains.k2 * (lambda8_hat - lambda7_hat);
    let cap = cfg.controller.warmup_end_cap().max(FALL_TIME);
    if rate.is_finite() && rate > 0.0 {
        (1.0 / rate).clamp(FALL_TIME, cap)
    } else {
        cap
    }
}

/// One agent's trust in its estimate, updated once per step from the state it broadcast
/// at the previous one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Trust {
    warmed_up: bool,
    /// The certificate, smoothed once the warm-up has ended: rises over [`RISE_TIME`],
    /// falls over [`FALL_TIME`].
    certificate: f64,
}

impl Trust {
    pub const fn new() -> Self {
        Self {
            warmed_up: false,
            certificate: 0.0,
        }
    }

    /// Takes this step's `time` and the certificate `bound` of the estimate `lambda7_hat`.
    /// The warm-up ends at the first step at or after `controller.warmup` at which the
    /// bound is within `warmup_tolerance` of λ̂7, or of λmin where λ̂7 is below it (a
    /// tolerance of 0: at `warmup`), or at the cap, and stays ended.
    pub fn observe(
        &mut self,
        cfg: &AgentConfig,
        time: f64,
        dt: f64,
        bound: f64,
        [lambda7_hat, lambda8_hat]: [f64; 2],
    ) {
        let c = &cfg.controller;
        // Smoothed from the end of the warm-up, so that the start's transient is not
        // carried over; restarted from the bound after a non-finite one, which would
        // otherwise stay infinite.
        let b = self.certificate;
        let smoothed = if !self.warmed_up || !b.is_finite() {
            bound
        } else {
            let tau = if bound > b {
                RISE_TIME
            } else {
                fall_time(cfg, lambda7_hat, lambda8_hat)
            };
            b + dt / (tau + dt) * (bound - b)
        };
        // A non-finite bound (an estimate that has not started) is not trusted at all.
        self.certificate = if smoothed.is_finite() {
            smoothed
        } else {
            f64::INFINITY
        };
        if !self.warmed_up && time >= c.warmup {
            // Against λmin where λ̂7 is below it: a team that is not rigid (λ7 = 0) has an
            // estimate that can be good, but no relative error.
            let scale = lambda7_hat.abs().max(cfg.potential.lambda_min);
            let certified = bound.is_finite() && bound <= c.warmup_tolerance * scale;
            self.warmed_up = c.warmup_tolerance == 0.0 || certified || time >= c.warmup_end_cap();
        }
    }

    /// Whether the warm-up has ended.
    pub fn warmed_up(&self) -> bool {
        self.warmed_up
    }

    /// How far below λ̂7 the barrier law acts: the smoothed certificate's excess over
    /// `barrier_margin`, at most another `barrier_margin` (the level the barrier holds is
    /// then `λmin + 2·barrier_margin` in λ̂7); 0 for the paper's law or with
    /// `controller.certified_margin = false`.
    pub fn excess(&self, cfg: &AgentConfig) -> f64 {
        let c = &cfg.controller;
        if c.law != ControlLaw::Barrier || !c.certified_margin {
            return 0.0;
        }
        (self.certificate - c.barrier_margin).clamp(0.0, c.barrier_margin)
    }
}

#[cfg(test)]
mod tests {
    use scenario::Scenario;

    use super::*;

    const DT: f64 = 1e-3;

    fn config(edit: impl FnOnce(&mut scenario::Controller)) -> AgentConfig {
        let text = "[agents]\npositions = [[0, 0, 1], [3, 0, 1], [0, 3, 1], [0, 0, 4], [3, 3, 4]]\nspecial = 0\n";
        let mut scenario = Scenario::from_toml_str(text, "trust", &[]).expect("valid");
        scenario.controller.warmup = 1.0;
        scenario.controller.warmup_cap = 3.0;
        scenario.controller.warmup_tolerance = 0.05;
        scenario.controller.barrier_margin = 0.5;
        scenario.potential.lambda_min = 1.0;
        edit(&mut scenario.controller);
        AgentConfig::from_scenario(&scenario, 0)
    }

    /// The time of the first step at which the warm-up has ended, for a certificate that
    /// falls as `bound(t)` against λ̂7 = 2.
    fn release(cfg: &AgentConfig, bound: impl Fn(f64) -> f64) -> Option<f64> {
        let mut trust = Trust::new();
        (0..10_000).map(|k| k as f64 * DT).find(|&t| {
            trust.observe(cfg, t, DT, bound(t), [2.0, 1e6]);
            trust.warmed_up()
        })
    }

    #[test]
    fn the_warm_up_ends_when_the_certificate_is_within_the_tolerance() {
        let cfg = config(|_| {});
        // Bound 2·e^{−t}: within 5 % of λ̂7 = 2 once e^{−t} ≤ 0.05, at t = ln 20 ≈ 2.996 s.
        let t = release(&cfg, |t| 2.0 * (-t).exp()).unwrap();
        assert!((t - 20f64.ln()).abs() < 2.0 * DT, "released at {t}");
        // Certified from the start: released at `warmup`, not before.
        let t = release(&cfg, |_| 1e-3).unwrap();
        assert!((t - 1.0).abs() < 0.5 * DT, "released at {t}");
        // A team that is not rigid, λ̂7 near 0: certified against λmin = 1.
        let mut trust = Trust::new();
        trust.observe(&cfg, 1.0, DT, 0.049, [1e-3, 1e6]);
        assert!(trust.warmed_up());
        let mut trust = Trust::new();
        trust.observe(&cfg, 1.0, DT, 0.051, [1e-3, 1e6]);
        assert!(!trust.warmed_up());
    }

    #[test]
    fn the_warm_up_ends_at_the_cap_or_at_warmup_without_a_tolerance() {
        let never = |_: f64| 1.0;
        let t = release(&config(|_| {}), never).unwrap();
        assert!((t - 3.0).abs() < 0.5 * DT, "released at {t}");
        let t = release(&config(|c| c.warmup_tolerance = 0.0), never).unwrap();
        assert!((t - 1.0).abs() < 0.5 * DT, "released at {t}");
        // A cap under `warmup` is `warmup`.
        let t = release(&config(|c| c.warmup_cap = 0.0), never).unwrap();
        assert!((t - 1.0).abs() < 0.5 * DT, "released at {t}");
        // A bound that is not finite never certifies.
        let t = release(&config(|_| {}), |_| f64::NAN).unwrap();
        assert!((t - 3.0).abs() < 0.5 * DT, "released at {t}");
    }

    #[test]
    fn the_excess_is_what_the_certificate_says_beyond_the_margin_at_most_the_margin() {
        let cfg = config(|_| {});
        let steady = |bound: f64| {
            let mut trust = Trust::new();
            trust.observe(&cfg, 0.0, DT, bound, [2.0, 1e6]);
            trust.excess(&cfg)
        };
        assert_eq!(steady(0.3), 0.0);
        assert_eq!(steady(0.5), 0.0);
        assert!((steady(0.7) - 0.2).abs() < 1e-12);
        assert_eq!(steady(5.0), 0.5);
        assert_eq!(steady(f64::INFINITY), 0.5);
        for off in [
            config(|c| c.certified_margin = false),
            config(|c| c.law = ControlLaw::Gradient),
        ] {
            let mut trust = Trust::new();
            trust.observe(&off, 0.0, DT, 5.0, [2.0, 1e6]);
            assert_eq!(trust.excess(&off), 0.0);
        }
    }

    #[test]
    fn the_smoothed_certificate_rises_over_its_rise_time_and_falls_over_its_fall_time() {
        let cfg = config(|c| {
            c.barrier_margin = 10.0;
            c.warmup = 0.0;
            c.warmup_tolerance = 0.0;
        });
        let mut trust = Trust::new();
        trust.observe(&cfg, 0.0, DT, 10.0, [2.0, 1e6]);
        // A step from 10 to 20 for RISE_TIME: 1 − e^{−1} of the way up.
        for k in 1..=(RISE_TIME / DT).round() as usize {
            trust.observe(&cfg, k as f64 * DT, DT, 20.0, [2.0, 1e6]);
        }
        let risen = trust.excess(&cfg) / 10.0;
        assert!((risen - (1.0 - (-1.0f64).exp())).abs() < 2e-3, "{risen}");
        // Back to 10 for FALL_TIME: e^{−1} of the excess left.
        let before = trust.excess(&cfg);
        for k in 1..=(FALL_TIME / DT).round() as usize {
            trust.observe(&cfg, 1.0 + k as f64 * DT, DT, 10.0, [2.0, 1e6]);
        }
        let left = trust.excess(&cfg) / before;
        assert!((left - (-1.0f64).exp()).abs() < 2e-3, "{left}");
        // Before the warm-up ends the bound is taken as it is: the start's transient is
        // not carried into the run.
        let cfg = config(|c| c.barrier_margin = 10.0);
        let mut trust = Trust::new();
        trust.observe(&cfg, 0.0, DT, 100.0, [2.0, 1e6]);
        trust.observe(&cfg, DT, DT, 12.0, [2.0, 1e6]);
        assert!((trust.excess(&cfg) - 2.0).abs() < 1e-12);
    }

    /// Where the power iteration is slower than `FALL_TIME` (a radio's k2), the certificate
    /// lets go over its time constant `1/(k2 (λ̂8 − λ̂7))`, at most the warm-up's cap; with
    /// no gap at all (or none known), over the cap.
    #[test]
    fn a_slow_iteration_lets_the_certificate_go_over_its_own_time_constant() {
        let cfg = config(|c| {
            c.barrier_margin = 10.0;
            c.warmup = 0.0;
            c.warmup_tolerance = 0.0;
            c.warmup_cap = 8.0;
        });
        let k2 = cfg.gains.k2;
        let fall = |lambda8_hat: f64| {
            let mut trust = Trust::new();
            trust.observe(&cfg, 0.0, DT, 20.0, [2.0, lambda8_hat]);
            let before = trust.excess(&cfg);
            let mut k = 0;
            while trust.excess(&cfg) > before * (-1.0f64).exp() {
                k += 1;
                trust.observe(&cfg, k as f64 * DT, DT, 10.0, [2.0, lambda8_hat]);
            }
            k as f64 * DT
        };
        // A gap of 1/(3 k2): a time constant of 3 s.
        let tau = fall(2.0 + 1.0 / (3.0 * k2));
        assert!((tau - 3.0).abs() < 0.01, "{tau}");
        assert!((fall(2.0 + 100.0 / k2) - FALL_TIME).abs() < 0.01);
        assert!((fall(2.0) - 8.0).abs() < 0.01);
        assert!((fall(f64::NAN) - 8.0).abs() < 0.01);
    }
}

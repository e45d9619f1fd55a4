//! Runtime evaluation of disturbance profiles: the scalar signal `s(t)` and its
//! exact mean over an integration step.
//!
//! Plants apply a disturbance as constant over each of their integration
//! steps, equal to the signal's mean over that step, so the impulse delivered
//! over any interval is the integral of `s(t)` exactly (a pulse that starts
//! between two steps delivers its declared impulse all the same).

use std::f64::consts::TAU;
use std::path::Path;

use feasible_model::rng::SplitMix64;

use crate::error::SpecError;
use crate::spec::{CsvSequence, DisturbanceSpec, load_csv_sequence};

/// State of a bounded random signal (advanced forward in time, restarted if asked for the past).
#[derive(Debug, Clone)]
struct RandomState {
    amplitude: f64,
    seed: u64,
    sample_period_s: f64,
    /// Filter gain per sample, `1 - exp(-2 pi f_c T)`; 1 without bandwidth.
    gain: f64,
    rng: SplitMix64,
    /// Index of the sample held in `value` (-1: none drawn yet).
    index: i64,
    value: f64,
    /// Sample cells that start at or after this time are 0 (infinite: no end).
    end_s: f64,
}

impl RandomState {
    fn restart(&mut self) {
        self.rng = SplitMix64::new(self.seed);
        self.index = -1;
        self.value = 0.0;
    }

    /// Value held on sample cell `j` (`t in [j T, (j+1) T)`).
    fn cell(&mut self, j: i64) -> f64 {
        if j < 0 || j as f64 * self.sample_period_s >= self.end_s {
            return 0.0;
        }
        if j < self.index {
            self.restart();
        }
        while self.index < j {
            let w = self.amplitude * self.rng.sym();
            // A convex combination of values within [-A, A] stays within it.
            self.value += self.gain * (w - self.value);
            self.index += 1;
        }
        self.value
    }
}

/// A scalar signal evaluator built from a [`DisturbanceSpec`]. Allocation-free
/// after construction.
#[derive(Debug, Clone)]
pub struct Signal {
    kind: SignalKind,
}

/// The length of `[t0, t1) ∩ [a, b)`.
fn overlap(t0: f64, t1: f64, a: f64, b: f64) -> f64 {
    (t1.min(b) - t0.max(a)).max(0.0)
}

/// `before` on `t < start_s`, `inside` on `[start_s, end_s)`, 0 from `end_s` on: a step
/// is a window that never ends, a pulse one that is 0 before it starts.
#[derive(Debug, Clone)]
struct Window {
    start_s: f64,
    end_s: f64,
    before: f64,
    inside: f64,
}

impl Window {
    fn at(&self, t: f64) -> f64 {
        if t < self.start_s {
            self.before
        } else if t < self.end_s {
            self.inside
        } else {
            0.0
        }
    }

    fn integral(&self, t0: f64, t1: f64) -> f64 {
        self.before * overlap(t0, t1, f64::NEG_INFINITY, self.start_s)
            + self.inside * overlap(t0, t1, self.start_s, self.end_s)
    }
}

/// `offset + amplitude sin(omega (t - start_s) + phase)` from `start_s` on, 0 before.
#[derive(Debug, Clone)]
struct Sinusoid {
    amplitude: f64,
    omega: f64,
    phase: f64,
    offset: f64,
    start_s: f64,
}

impl Sinusoid {
    fn at(&self, t: f64) -> f64 {
        if t < self.start_s {
            0.0
        } else {
            self.offset + self.amplitude * (self.omega * (t - self.start_s) + self.phase).sin()
        }
    }

    fn integral(&self, t0: f64, t1: f64) -> f64 {
        let a = t0.max(self.start_s);
        if t1 <= a {
            return 0.0;
        }
        let angle = |t: f64| self.omega * (t - self.start_s) + self.phase;
        // Integral of sin(angle(t)) from a to t1.
        let integral = (angle(a).cos() - angle(t1).cos()) / self.omega;
        self.offset * (t1 - a) + self.amplitude * integral
    }
}

#[derive(Debug, Clone)]
enum SignalKind {
    Constant(f64),
    Window(Window),
    Sinusoid(Sinusoid),
    Random(RandomState),
    Decaying { scale: f64 },
    Sequence(CsvSequence),
}

impl Signal {
    /// Builds the evaluator; a CSV path is resolved against `base_dir` and loaded
    /// (and its values checked against the declared bound).
    pub fn from_spec(spec: &DisturbanceSpec, base_dir: &Path) -> Result<Self, SpecError> {
        spec.validate()?;
        let kind = match spec {
            DisturbanceSpec::Constant(s) => SignalKind::Constant(s.value),
            DisturbanceSpec::Step(s) => SignalKind::Window(Window {
                start_s: s.at_s,
                end_s: f64::INFINITY,
                before: s.before,
                inside: s.value,
            }),
            DisturbanceSpec::Pulse(s) => SignalKind::Window(Window {
                start_s: s.start_s,
                end_s: s.start_s + s.duration_s,
                before: 0.0,
                inside: s.impulse / s.duration_s,
            }),
            DisturbanceSpec::Sinusoid(s) => SignalKind::Sinusoid(Sinusoid {
                amplitude: s.amplitude,
                omega: TAU * s.frequency_hz,
                phase: s.phase_rad,
                offset: s.offset,
                start_s: s.start_s,
            }),
            DisturbanceSpec::Random(s) => {
                let gain = match s.bandwidth_hz {
                    Some(f) => 1.0 - (-TAU * f * s.sample_period_s).exp(),
                    None => 1.0,
                };
                SignalKind::Random(RandomState {
                    amplitude: s.amplitude,
                    seed: s.seed,
                    sample_period_s: s.sample_period_s,
                    gain,
                    rng: SplitMix64::new(s.seed),
                    index: -1,
                    value: 0.0,
                    end_s: s.end_s.unwrap_or(f64::INFINITY),
                })
            }
            DisturbanceSpec::Decaying(s) => SignalKind::Decaying { scale: s.scale },
            DisturbanceSpec::Csv(s) => {
                let path = if s.path.is_absolute() {
                    s.path.clone()
                } else {
                    base_dir.join(&s.path)
                };
                let seq = load_csv_sequence(&path)?;
                let bound = spec.bound();
                if let Some((i, v)) = seq
                    .values
                    .iter()
                    .enumerate()
                    .find(|(_, v)| v.abs() > bound * (1.0 + 1e-12))
                {
                    return Err(SpecError::Csv {
                        line: seq.lines.get(i).copied().unwrap_or(i + 1),
                        file: path,
                        column: 1,
                        reason: format!("value {v} exceeds the declared bound {bound}"),
                    });
                }
                SignalKind::Sequence(seq)
            }
        };
        Ok(Signal { kind })
    }

    /// Restarts the signal's internal state (random generator).
    pub fn restart(&mut self) {
        if let SignalKind::Random(r) = &mut self.kind {
            r.restart();
        }
    }

    /// The value at time `t` within controller period `k` (0-based).
    pub fn at(&mut self, k: u64, t: f64) -> f64 {
        match &mut self.kind {
            SignalKind::Constant(v) => *v,
            SignalKind::Window(w) => w.at(t),
            SignalKind::Sinusoid(s) => s.at(t),
            SignalKind::Random(r) => {
                let j = (t / r.sample_period_s).floor() as i64;
                r.cell(j)
            }
            SignalKind::Decaying { scale } => *scale / (k as f64 + 1.0),
            SignalKind::Sequence(seq) => {
                let i = seq.times_s.partition_point(|&ti| ti <= t);
                if i == 0 {
                    0.0
                } else {
                    seq.values.get(i - 1).copied().unwrap_or(0.0)
                }
            }
        }
    }

    /// The exact mean of the signal over `[t0, t1)` within controller period `k`
    /// (`at(k, t0)` if the interval is empty).
    pub fn mean(&mut self, k: u64, t0: f64, t1: f64) -> f64 {
        let h = t1 - t0;
        if h <= 0.0 {
            return self.at(k, t0);
        }
        // The part of the step `[t0, t1)` that lies in `[a, b)`.
        let in_step = |a: f64, b: f64| overlap(t0, t1, a, b);
        match &mut self.kind {
            SignalKind::Constant(v) => *v,
            SignalKind::Window(w) => w.integral(t0, t1) / h,
            SignalKind::Sinusoid(s) => s.integral(t0, t1) / h,
            SignalKind::Random(r) => {
                let tp = r.sample_period_s;
                let j0 = (t0 / tp).floor() as i64;
                let j1 = ((t1 / tp).ceil() as i64).max(j0 + 1);
                let mut acc = 0.0;
                for j in j0..j1 {
                    let a = j as f64 * tp;
                    let w = in_step(a, a + tp);
                    if w > 0.0 {
                        acc += r.cell(j) * w;
                    }
                }
                acc / h
            }
            SignalKind::Decaying { scale } => *scale / (k as f64 + 1.0),
            SignalKind::Sequence(seq) => {
                let mut i = seq.times_s.partition_point(|&ti| ti <= t0);
                let mut acc = 0.0;
                // Segment before the first row is 0.
                loop {
                    let start = if i == 0 {
                        f64::NEG_INFINITY
                    } else {
                        seq.times_s.get(i - 1).copied().unwrap_or(f64::NEG_INFINITY)
                    };
                    let end = seq.times_s.get(i).copied().unwrap_or(f64::INFINITY);
                    let v = if i == 0 {
                        0.0
                    } else {
                        seq.values.get(i - 1).copied().unwrap_or(0.0)
                    };
                    acc += v * in_step(start, end);
                    if end >= t1 || i >= seq.times_s.len() {
                        break;
                    }
                    i += 1;
                }
                acc / h
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::{PulseDisturbance, RandomDisturbance, SinusoidDisturbance};

    fn joint() -> Option<String> {
        Some("j".into())
    }

    #[test]
    fn pulse_mean_integrates_to_the_impulse_on_any_grid() {
        let spec = DisturbanceSpec::Pulse(PulseDisturbance {
            joint: joint(),
            link: None,
            force: None,
            torque: None,
            point: None,
            bound: 100.0,
            start_s: 0.01234,
            duration_s: 0.0071,
            impulse: 0.3,
        });
        let mut s = Signal::from_spec(&spec, Path::new(".")).expect("signal");
        for h in [1e-4, 3.3e-4, 1e-3] {
            let n = (0.05 / h) as usize;
            let total: f64 = (0..n)
                .map(|i| s.mean(0, i as f64 * h, (i + 1) as f64 * h) * h)
                .sum();
            assert!((total - 0.3).abs() < 1e-12, "h = {h}: {total}");
        }
    }

    #[test]
    fn sinusoid_mean_is_the_exact_average() {
        let spec = DisturbanceSpec::Sinusoid(SinusoidDisturbance {
            joint: joint(),
            link: None,
            force: None,
            torque: None,
            point: None,
            bound: 3.0,
            amplitude: 2.0,
            frequency_hz: 1.0,
            phase_rad: 0.0,
            offset: 1.0,
            start_s: 0.0,
        });
        let mut s = Signal::from_spec(&spec, Path::new(".")).expect("signal");
        // Over a full period the sinusoid averages to its offset; over the first
        // quarter, 1 + 2 * (1 - cos(pi/2)) / (2 pi * 0.25) = 1 + 4/pi.
        assert!((s.mean(0, 0.0, 1.0) - 1.0).abs() < 1e-12);
        assert!((s.mean(0, 0.0, 0.25) - (1.0 + 4.0 / std::f64::consts::PI)).abs() < 1e-12);
    }

    #[test]
    fn random_with_an_end_is_the_same_signal_up_to_it_and_zero_after() {
        let spec = |end_s: Option<f64>| {
            DisturbanceSpec::Random(RandomDisturbance {
                joint: joint(),
                link: None,
                force: None,
                torque: None,
                point: None,
                bound: 1.0,
                amplitude: 1.0,
                seed: 3,
                sample_period_s: 0.1,
                bandwidth_hz: None,
                end_s,
            })
        };
        let mut open = Signal::from_spec(&spec(None), Path::new(".")).expect("signal");
        let mut ended = Signal::from_spec(&spec(Some(1.0)), Path::new(".")).expect("signal");
        for i in 0..20 {
            let t = i as f64 * 0.1 + 0.05;
            let (a, b) = (open.at(0, t), ended.at(0, t));
            if t < 1.0 {
                assert_eq!(a, b, "t = {t}");
            } else {
                assert_eq!(b, 0.0, "t = {t}");
            }
        }
        // The mean over a step that straddles the end counts only the cell before it.
        let cell = open.at(0, 0.95);
        assert!((ended.mean(0, 0.9, 1.1) - cell / 2.0).abs() < 1e-12);
    }

    #[test]
    fn random_stays_within_its_bound_and_repeats_with_its_seed() {
        let spec = |bw: Option<f64>| {
            DisturbanceSpec::Random(RandomDisturbance {
                joint: joint(),
                link: None,
                force: None,
                torque: None,
                point: None,
                bound: 0.5,
                amplitude: 0.5,
                seed: 7,
                sample_period_s: 1e-3,
                bandwidth_hz: bw,
                end_s: None,
            })
        };
        for bw in [None, Some(5.0)] {
            let mut a = Signal::from_spec(&spec(bw), Path::new(".")).expect("signal");
            let mut b = Signal::from_spec(&spec(bw), Path::new(".")).expect("signal");
            let xs: Vec<f64> = (0..5000).map(|i| a.at(0, i as f64 * 1e-3)).collect();
            let ys: Vec<f64> = (0..5000).map(|i| b.at(0, i as f64 * 1e-3)).collect();
            assert_eq!(xs, ys);
            assert!(xs.iter().all(|v| v.abs() <= 0.5));
            let peak = xs.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            // Unfiltered uniform samples come close to the bound; the filtered signal is smaller.
            if bw.is_none() {
                assert!(peak > 0.49, "{peak}");
            } else {
                assert!(peak < 0.45, "{peak}");
            }
            // Asking for the past restarts the generator and gives the same values.
            assert_eq!(a.at(0, 0.0), xs[0]);
            assert_eq!(a.at(0, 0.010), xs[10]);
        }
    }

    #[test]
    fn csv_sequence_holds_values_and_checks_the_bound() {
        let dir = std::env::temp_dir().join(format!("feasible-plant-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        std::fs::write(dir.join("d.csv"), "t_s,value\n0.1,1.0\n0.3,-2.0\n").expect("write");
        let spec = |bound: f64| {
            DisturbanceSpec::Csv(crate::spec::CsvDisturbance {
                joint: joint(),
                link: None,
                force: None,
                torque: None,
                point: None,
                bound,
                path: "d.csv".into(),
            })
        };
        let mut s = Signal::from_spec(&spec(2.0), &dir).expect("signal");
        assert_eq!(
            (s.at(0, 0.05), s.at(0, 0.1), s.at(0, 0.29), s.at(0, 5.0)),
            (0.0, 1.0, 1.0, -2.0)
        );
        // Mean over [0, 0.4): 0.2 * 1 + 0.1 * (-2) = 0 over 0.4 s.
        assert!(s.mean(0, 0.0, 0.4).abs() < 1e-15);
        let err = Signal::from_spec(&spec(1.5), &dir).expect_err("bound");
        assert!(
            err.to_string().contains("d.csv:3:1: value -2 exceeds"),
            "{err}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}

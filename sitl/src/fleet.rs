//! The swarm's simulated autopilots and what each flew: the per-tick work
//! both drivers do the same way (thread mode, [`crate::runner`];
//! `--processes`, [`crate::process`]). They differ in how a drone's node
//! is reached and when its launch is known; spawning, stepping the physics
//! to the tick and recording the flown states are here once, so the
//! drivers cannot drift apart.

use crate::autopilot::{Autopilot, AutopilotStats};
use crate::drone::NodeReport;
use crate::options::RunOptions;
use crate::plans::GroundPlan;

/// What one drone did.
#[derive(Debug, Clone)]
pub struct DroneRun {
    /// The onboard instance's final report.
    pub report: NodeReport,
    /// Shared-clock times of the flown samples, s.
    pub flown_t: Vec<f64>,
    /// Flown positions, ENU m.
    pub flown_p: Vec<[f64; 3]>,
    /// Flown velocities, m/s.
    pub flown_v: Vec<[f64; 3]>,
    /// Flown accelerations (commanded, after saturation), m/s².
    pub flown_a: Vec<[f64; 3]>,
    /// The autopilot's counters.
    pub autopilot: AutopilotStats,
    /// The drone's start, ENU m.
    pub start: [f64; 3],
    /// When [`record`](Self::record) takes the next sample (autopilot
    /// clock, s); `None` until the autopilot is spawned.
    next_sample_s: Option<f64>,
}

impl DroneRun {
    /// Drone `k` of `ground`'s formation before anything happened.
    pub fn waiting(ground: &GroundPlan, k: usize) -> DroneRun {
        DroneRun::at(crate::plans::start_position(&ground.formation, k))
    }

    /// A drone at `start` before anything happened (`sitl compare`'s
    /// online baselines, which have no ground plan).
    pub fn at(start: [f64; 3]) -> DroneRun {
        DroneRun {
            report: NodeReport::waiting(),
            flown_t: Vec::new(),
            flown_p: Vec::new(),
            flown_v: Vec::new(),
            flown_a: Vec::new(),
            autopilot: AutopilotStats::default(),
            start,
            next_sample_s: None,
        }
    }

    /// Records `ap`'s state every `period_s` of its clock, the first sample
    /// being the state it was spawned in. Both harnesses call it after the
    /// spawn and after every advance: a call finds a sample due or not, so
    /// no instant is recorded twice, whoever calls it how often (the spawn
    /// state used to be pushed by the spawn and again by the tick-counting
    /// recorder, since the spawn tick runs no physics step).
    ///
    /// # Panics
    /// If `period_s` is not > 0.
    pub fn record(&mut self, ap: &Autopilot, period_s: f64) {
        assert!(period_s > 0.0, "the recording period must be > 0");
        if !ap.is_flying() {
            return;
        }
        let due = *self.next_sample_s.get_or_insert(ap.t);
        // The autopilot's clock is a sum of physics steps: half a step of
        // slack takes the step nearest to each sampling instant.
        let slack = 0.5 * ap.step_s();
        if ap.t + slack < due {
            return;
        }
        self.flown_t.push(ap.t);
        self.flown_p.push(ap.p);
        self.flown_v.push(ap.v);
        self.flown_a.push(ap.a);
        let mut next = due + period_s;
        while next <= ap.t + slack {
            next += period_s;
        }
        self.next_sample_s = Some(next);
    }
}

/// Every drone's simulated autopilot (drone k is MAVLink system k + 1) and
/// its record.
pub struct Fleet {
    autopilots: Vec<Autopilot>,
    runs: Vec<DroneRun>,
    record_s: f64,
}

impl Fleet {
    /// The autopilots of `ground`'s drones in `opts`' world, on the ground.
    pub fn new(ground: &GroundPlan, opts: &RunOptions) -> Fleet {
        let params = opts.autopilot_params();
        let k_count = ground.drone_plans.len();
        Fleet {
            autopilots: (0..k_count)
                .map(|k| Autopilot::with_sim((k + 1) as u8, params, &opts.sim, k))
                .collect(),
            runs: (0..k_count).map(|k| DroneRun::waiting(ground, k)).collect(),
            record_s: 1.0 / opts.record_hz,
        }
    }

    /// Drone `k`'s start, ENU m.
    pub fn start(&self, k: usize) -> [f64; 3] {
        self.runs[k].start
    }

    /// MAVLink bytes from drone `k`'s node, arrived at `now`.
    pub fn receive(&mut self, k: usize, now: f64, bytes: &[u8]) {
        self.autopilots[k].receive(now, bytes);
    }

    /// Steps drone `k`'s autopilot to `next` (s) and records what it flew.
    /// A drone still on the ground whose `launch` time (s) falls by `next`
    /// is first spawned then, in the state (position, velocity) that the
    /// launch's function gives. Returns the MAVLink bytes the autopilot
    /// sent back (state reports and heartbeats for the node).
    pub fn advance<F>(&mut self, k: usize, next: f64, launch: Option<(f64, F)>) -> Vec<u8>
    where
        F: FnOnce() -> ([f64; 3], [f64; 3]),
    {
        let (ap, run) = (&mut self.autopilots[k], &mut self.runs[k]);
        if let (Some((l, first_state)), false) = (launch, ap.is_flying()) {
            if next + 1e-9 >= l {
                let (p, v) = first_state();
                ap.spawn(l, p, v);
                run.record(ap, self.record_s);
            }
        }
        let mut back = Vec::new();
        ap.advance(next, &mut back);
        run.record(ap, self.record_s);
        back
    }

    /// What every drone flew, with its autopilot's counters and its node's
    /// final report (`None`: the one it has).
    pub fn finish(self, reports: Vec<Option<NodeReport>>) -> Vec<DroneRun> {
        self.runs
            .into_iter()
            .zip(self.autopilots)
            .zip(reports)
            .map(|((mut run, ap), report)| {
                if let Some(r) = report {
                    run.report = r;
                }
                run.autopilot = ap.stats;
                run
            })
            .collect()
    }
}

/// How much later than its agreed end a flight ends whose drones paused
/// for up to `paused_s` (holds, the monitor's rule): the pause, and 0.1 s
/// more since the reports say it to a tenth of a second.
pub fn pause_slack_s(paused_s: f64) -> f64 {
    if paused_s > 0.0 {
        paused_s + 0.1
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::AutopilotParams;

    #[test]
    fn the_spawn_state_is_recorded_once_then_every_period() {
        let (tick, period) = (0.005, 0.02);
        let mut ap = Autopilot::new(1, AutopilotParams::default());
        let mut run = DroneRun::at([0.0; 3]);
        let mut out = Vec::new();
        run.record(&ap, period);
        assert!(
            run.flown_t.is_empty(),
            "nothing is recorded before the spawn"
        );
        ap.spawn(1.0, [0.5, 0.0, 2.0], [0.0, 3.5, 0.0]);
        run.record(&ap, period);
        // The spawn tick runs no physics step; the harness records again.
        ap.advance(1.0, &mut out);
        run.record(&ap, period);
        for i in 1..=398 {
            ap.advance(1.0 + i as f64 * tick, &mut out);
            run.record(&ap, period);
            run.record(&ap, period);
        }
        assert_eq!(run.flown_t[0], 1.0);
        assert_eq!(run.flown_p[0], [0.5, 0.0, 2.0]);
        assert_eq!(run.flown_v[0], [0.0, 3.5, 0.0]);
        assert_eq!(run.flown_t.len(), 100, "1.00, 1.02, …, 2.98 s");
        for w in run.flown_t.windows(2) {
            assert!((w[1] - w[0] - period).abs() < 1e-9, "{w:?}");
        }
        let n = run.flown_t.len();
        assert!(run.flown_p.len() == n && run.flown_v.len() == n && run.flown_a.len() == n);
    }
}

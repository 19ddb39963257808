//! Reachable boxes of the leader at every waypoint.
//!
//! Every feasible trajectory starts at the fixed start state and passes the
//! goal state at one arrival step j. Each velocity component changes by at
//! most a_max·t_s per step and never exceeds v_max (both polytopes lie inside
//! their balls), so interval arithmetic along the trapezoidal position update
//! bounds every position and velocity component at every waypoint, forward
//! from the start and forward/backward from the goal, and before arrival no
//! axis strays farther than a turn that leaves the time to come back
//! ([`super::excursion`]). The intersection is a
//! valid box for *every* feasible trajectory: the big-M constants derived
//! from it never cut off a feasible point, and obstacles a waypoint cannot
//! reach need no binaries at all.

use super::excursion;

/// A closed interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    fn new(lo: f64, hi: f64) -> Interval {
        Interval { lo, hi }
    }

    fn hull(self, o: Interval) -> Interval {
        Interval::new(self.lo.min(o.lo), self.hi.max(o.hi))
    }

    /// True if the interval is non-empty.
    pub fn is_empty(self) -> bool {
        self.lo > self.hi
    }

    /// True if `x` lies within, with a small tolerance.
    pub fn contains(self, x: f64) -> bool {
        x >= self.lo - 1e-9 && x <= self.hi + 1e-9
    }
}

/// Per-axis boxes of position and velocity at one waypoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateBox {
    /// Position interval per axis.
    pub p: [Interval; 3],
    /// Velocity interval per axis.
    pub u: [Interval; 3],
}

/// Inputs to the reach computation.
#[derive(Debug, Clone, Copy)]
pub struct ReachInput {
    /// Start position and velocity.
    pub start: ([f64; 3], [f64; 3]),
    /// Goal position and velocity.
    pub goal: ([f64; 3], [f64; 3]),
    /// v_max, a_max.
    pub v_max: f64,
    /// Acceleration limit.
    pub a_max: f64,
    /// t_s.
    pub dt: f64,
    /// N.
    pub steps: usize,
}

/// The result: boxes per waypoint and the arrival steps that remain possible.
#[derive(Debug, Clone)]
pub struct Reach {
    /// One box per waypoint, valid for every feasible trajectory.
    pub boxes: Vec<StateBox>,
    /// 0-based arrival steps the goal can be reached at.
    pub arrival_steps: Vec<usize>,
}

/// Intervals that should meet but miss by rounding are widened to cover both
/// ends instead of being declared empty.
const MEET_TOL: f64 = 1e-9;

fn meet(a: Interval, b: Interval) -> Option<Interval> {
    let (lo, hi) = (a.lo.max(b.lo), a.hi.min(b.hi));
    if lo <= hi {
        Some(Interval::new(lo, hi))
    } else if lo <= hi + MEET_TOL {
        Some(Interval::new(hi, lo))
    } else {
        None
    }
}

/// Computes the boxes for arrival at any of `candidates` (0-based steps).
/// Returns `None` if the goal cannot be reached at any candidate step.
pub fn reach(input: &ReachInput, candidates: &[usize]) -> Option<Reach> {
    reach_within(input, candidates, &|_| f64::INFINITY, &|_, _| false)
}

/// The per-arrival budget of velocity change: for arrival at step j, no
/// trajectory of interest changes its velocity by more than `budget(j)` in
/// total (Σ over intervals and axes of |Δu|, m/s). The MILP derives it from
/// an incumbent's objective (see `bounds`); `f64::INFINITY` is no budget.
pub type Budget<'a> = &'a dyn Fn(usize) -> f64;

/// `blocked(i, box)`: whether no point of waypoint i's box is allowed (it
/// lies inside an obstacle). An arrival step one of whose boxes is blocked
/// is impossible.
pub type Blocked<'a> = &'a dyn Fn(usize, &StateBox) -> bool;

/// The boxes of every trajectory that arrives at one of `candidates` within
/// `budget(j)`. For each arrival step j on its own: velocity intervals from
/// the acceleration ramps out of both fixed states, the speed limit and the
/// budget; then positions integrated from those intervals forward from the
/// start, back from the goal and on past it, each pass tightening the last.
/// The hull over the arrival steps that stay non-empty and unblocked is the
/// answer.
pub fn reach_within(
    input: &ReachInput,
    candidates: &[usize],
    budget: Budget,
    blocked: Blocked,
) -> Option<Reach> {
    let n = input.steps;
    let dv = input.a_max * input.dt;
    let mut arrival_steps = Vec::new();
    let mut hull: Option<Vec<StateBox>> = None;
    for &j in candidates {
        if j >= n {
            continue;
        }
        let Some(boxes) = arrival_boxes(input, j, budget(j), dv) else {
            continue;
        };
        if boxes.iter().enumerate().any(|(i, b)| blocked(i, b)) {
            continue;
        }
        arrival_steps.push(j);
        hull = Some(match hull {
            None => boxes,
            Some(h) => h
                .iter()
                .zip(&boxes)
                .map(|(x, y)| StateBox {
                    p: [0, 1, 2].map(|a| x.p[a].hull(y.p[a])),
                    u: [0, 1, 2].map(|a| x.u[a].hull(y.u[a])),
                })
                .collect(),
        });
    }
    Some(Reach {
        boxes: hull?,
        arrival_steps,
    })
}

/// The boxes for arrival at step `j` with velocity-change budget `b`, or
/// `None` if no trajectory fits.
fn arrival_boxes(input: &ReachInput, j: usize, b: f64, dv: f64) -> Option<Vec<StateBox>> {
    let n = input.steps;
    let (p0, u0) = input.start;
    let (pg, ug) = input.goal;
    // What each axis must spend before arrival: the displacement fixes the
    // trapezoidal average of its velocities, which the largest (or least)
    // of them reaches, so the velocity runs from u0 to beyond that average
    // and back to ug unless the average lies between the two.
    let must: [f64; 3] = [0, 1, 2].map(|a| {
        let (lo, hi) = (u0[a].min(ug[a]), u0[a].max(ug[a]));
        if j == 0 {
            return hi - lo;
        }
        let mean = (pg[a] - p0[a]) / (j as f64 * input.dt);
        if mean > hi {
            2.0 * mean - u0[a] - ug[a]
        } else if mean < lo {
            u0[a] + ug[a] - 2.0 * mean
        } else {
            hi - lo
        }
    });
    // Each axis's share is at least |u_g − u₀|, so this covers Σ|u_g − u₀|.
    let spent: f64 = must.iter().sum();
    if b < spent {
        return None;
    }
    let vlim = Interval::new(-input.v_max, input.v_max);
    let mut boxes = Vec::with_capacity(n);
    for i in 0..n {
        let mut u = [vlim; 3];
        for (a, ua) in u.iter_mut().enumerate() {
            let ramp0 = Interval::new(u0[a] - i as f64 * dv, u0[a] + i as f64 * dv);
            let k = i.abs_diff(j) as f64;
            let rampg = Interval::new(ug[a] - k * dv, ug[a] + k * dv);
            // Before arrival the velocity goes u0 → u_i → ug, so on this axis
            // |u_i − u0| + |ug − u_i| ≤ b − (what the other axes must spend);
            // after it, every axis has spent its share already.
            let spend = if i <= j {
                let others = spent - must[a];
                let slack = ((b - others - (u0[a] - ug[a]).abs()) / 2.0).max(0.0);
                Interval::new(u0[a].min(ug[a]) - slack, u0[a].max(ug[a]) + slack)
            } else {
                let slack = (b - spent).max(0.0);
                Interval::new(ug[a] - slack, ug[a] + slack)
            };
            *ua = meet(meet(meet(ramp0, rampg)?, spend)?, vlim)?;
        }
        boxes.push(StateBox {
            p: [Interval::new(f64::NEG_INFINITY, f64::INFINITY); 3],
            u,
        });
    }
    let step = |b: &[StateBox], i: usize, a: usize| {
        // p_{i+1} − p_i = (u_i + u_{i+1})·t_s/2
        Interval::new(
            (b[i].u[a].lo + b[i + 1].u[a].lo) * input.dt / 2.0,
            (b[i].u[a].hi + b[i + 1].u[a].hi) * input.dt / 2.0,
        )
    };
    for a in 0..3 {
        boxes[0].p[a] = Interval::new(p0[a], p0[a]);
        // Forward from the start.
        for i in 1..n {
            let d = step(&boxes, i - 1, a);
            let prev = boxes[i - 1].p[a];
            boxes[i].p[a] = Interval::new(prev.lo + d.lo, prev.hi + d.hi);
        }
        // Up to arrival, no farther than a turn that leaves time to come
        // back (the passes then carry that inwards).
        let (lo, hi) = excursion::interval(
            &excursion::Axis {
                start: (p0[a], u0[a]),
                goal: (pg[a], ug[a]),
                v_max: input.v_max,
                a_max: input.a_max,
            },
            j as f64 * input.dt,
        );
        for b in &mut boxes[..=j] {
            b.p[a] = meet(b.p[a], Interval::new(lo, hi))?;
        }
        // Through the goal, then back from it.
        boxes[j].p[a] = meet(boxes[j].p[a], Interval::new(pg[a], pg[a]))?;
        for i in (0..j).rev() {
            let d = step(&boxes, i, a);
            let next = boxes[i + 1].p[a];
            boxes[i].p[a] = meet(boxes[i].p[a], Interval::new(next.lo - d.hi, next.hi - d.lo))?;
        }
        // And forward again, which carries the goal's pin past arrival.
        for i in 1..n {
            let d = step(&boxes, i - 1, a);
            let prev = boxes[i - 1].p[a];
            boxes[i].p[a] = meet(boxes[i].p[a], Interval::new(prev.lo + d.lo, prev.hi + d.hi))?;
        }
    }
    Some(boxes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input() -> ReachInput {
        ReachInput {
            start: ([0.0, 0.0, 2.0], [0.0, 3.5, 0.0]),
            goal: ([3.0, 40.0, 5.0], [0.0, 3.5, 0.0]),
            v_max: 4.0,
            a_max: 0.4,
            dt: 0.4,
            steps: 60,
        }
    }

    #[test]
    fn constant_velocity_path_lies_in_every_box() {
        // Start = goal dynamics: a straight line at constant speed that hits
        // the goal at step 30 must lie inside the boxes.
        let mut inp = input();
        inp.goal = ([0.0, 3.5 * 0.4 * 30.0, 2.0], [0.0, 3.5, 0.0]);
        let r = reach(&inp, &(30..60).collect::<Vec<_>>()).expect("reachable");
        assert!(r.arrival_steps.contains(&30));
        for (i, b) in r.boxes.iter().enumerate() {
            let y = 3.5 * 0.4 * i as f64;
            assert!(b.p[1].contains(y), "step {i}: {y} not in {:?}", b.p[1]);
            assert!(b.p[0].contains(0.0) && b.u[1].contains(3.5));
        }
    }

    #[test]
    fn early_arrival_steps_are_excluded() {
        // 40 m at no more than 4 m/s needs at least 25 steps of 0.4 s.
        let r = reach(&input(), &(0..60).collect::<Vec<_>>()).expect("reachable");
        assert!(r.arrival_steps.iter().all(|&j| j >= 25));
        assert!(reach(&input(), &[3, 4, 5]).is_none());
    }

    /// Random trajectories within the limits, each with the goal where it
    /// ends and the budget it spends: every state lies in its boxes.
    #[test]
    fn trajectories_spending_the_budget_lie_in_their_boxes() {
        let mut rng = crate::rng::SplitMix64(0x2545_F491_4F6C_DD1D);
        let mut next = move || rng.unit();
        let base = input();
        let dv = base.a_max * base.dt;
        for case in 0..200 {
            let j = 25 + (next() * 30.0) as usize;
            let mut u = vec![base.start.1];
            for _ in 0..j {
                let last = *u.last().expect("start");
                let mut w = [0, 1, 2].map(|a| last[a] + dv * (2.0 * next() - 1.0) / 1.8);
                let speed = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
                if speed > base.v_max {
                    w = w.map(|c| c * base.v_max / speed);
                }
                u.push(w);
            }
            let mut p = vec![base.start.0];
            for i in 1..=j {
                let q = p[i - 1];
                p.push([0, 1, 2].map(|a| q[a] + (u[i - 1][a] + u[i][a]) * base.dt / 2.0));
            }
            let spent: f64 = u
                .windows(2)
                .map(|w| (0..3).map(|a| (w[1][a] - w[0][a]).abs()).sum::<f64>())
                .sum();
            let inp = ReachInput {
                goal: (p[j], u[j]),
                steps: j + 1,
                ..base
            };
            let budget = spent * (1.0 + 1e-9) + 1e-9;
            let r = reach_within(&inp, &[j], &|_| budget, &|_, _| false)
                .unwrap_or_else(|| panic!("case {case}: its own budget rules it out"));
            for i in 0..=j {
                for a in 0..3 {
                    let (bp, bu) = (r.boxes[i].p[a], r.boxes[i].u[a]);
                    let tol = 1e-7;
                    assert!(
                        bp.lo - tol <= p[i][a] && p[i][a] <= bp.hi + tol,
                        "case {case}, waypoint {i}, axis {a}: p {} outside {bp:?}",
                        p[i][a]
                    );
                    assert!(
                        bu.lo - tol <= u[i][a] && u[i][a] <= bu.hi + tol,
                        "case {case}, waypoint {i}, axis {a}: u {} outside {bu:?}",
                        u[i][a]
                    );
                }
            }
        }
    }

    /// A trajectory at the edge of its boxes: y drops by 0.16 m/s at once
    /// and holds, so it spends little more than its displacement needs; x
    /// ramps to 1 m/s and back. x's velocity box must still reach 1 m/s with
    /// the budget both spend, which it does by only 0.16/30 m/s.
    #[test]
    fn a_trajectory_at_the_edge_of_its_budget_stays_inside() {
        let base = input();
        let (j, dv) = (30usize, base.a_max * base.dt);
        let ramp = (1.0 / dv).ceil() as usize;
        let u: Vec<[f64; 3]> = (0..=j)
            .map(|i| {
                let x = (i.min(j - i) as f64 * dv).min(1.0);
                let y = if i == 0 || i == j { 3.5 } else { 3.5 - dv };
                [x, y, 0.0]
            })
            .collect();
        assert!(u.iter().any(|w| w[0] == 1.0) && ramp < j / 2);
        let mut p = vec![[0.0, 0.0, 2.0]];
        for i in 1..=j {
            let q = p[i - 1];
            p.push([0, 1, 2].map(|a| q[a] + (u[i - 1][a] + u[i][a]) * base.dt / 2.0));
        }
        let spent = 2.0 * 1.0 + 2.0 * dv;
        let inp = ReachInput {
            start: (p[0], u[0]),
            goal: (p[j], u[j]),
            steps: j + 1,
            ..base
        };
        let r = reach_within(&inp, &[j], &|_| spent * (1.0 + 1e-12), &|_, _| false)
            .expect("its own budget fits");
        for (i, (b, w)) in r.boxes.iter().zip(&u).enumerate() {
            assert!(b.u[0].hi >= w[0] - 1e-12, "waypoint {i}: {:?}", b.u[0]);
        }
        let widest = r.boxes.iter().map(|b| b.u[0].hi).fold(0.0, f64::max);
        assert!(
            widest - 1.0 < dv / j as f64 + 1e-9,
            "x speed up to {widest}"
        );
    }

    #[test]
    fn a_budget_below_what_the_displacement_needs_rules_the_step_out() {
        // 40 m in 31 steps of 0.4 s averages 3.226 m/s from and back to
        // 3.5 m/s: y alone must change its velocity by 2·(3.5 − 3.226);
        // z climbs 3 m and x moves 3 m, each at least 2·0.242 m/s.
        let inp = ReachInput {
            steps: 32,
            ..input()
        };
        let need = 2.0 * (3.5 - 40.0 / 12.4) + 2.0 * 2.0 * 3.0 / 12.4;
        assert!(reach_within(&inp, &[31], &|_| need * 0.99, &|_, _| false).is_none());
        let r = reach_within(&inp, &[31], &|_| need * 1.5, &|_, _| false).expect("reachable");
        // x must spend 2·0.242 m/s itself, the others the rest of the need:
        // before arrival its velocity strays from zero by at most half of
        // its own share plus the spare, not half of the whole budget.
        let (spare, own) = (need * 0.5, 2.0 * 3.0 / 12.4);
        let widest = r.boxes[..31]
            .iter()
            .map(|b| b.u[0].hi)
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            (widest - (own + spare) / 2.0).abs() < 1e-9,
            "x speed up to {widest}"
        );
        assert!(widest < 0.5 * need * 1.5 - 0.1);
    }
}
